// cotreg eval DATASET: registers every pair, writes per-pair + summary JSON and a Markdown table.
// cotreg eval DATASET --table: the paper's Tables 1 and 2 (pipeline/eval/), resumable.
#include <sys/stat.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <limits>

#include "common/check.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/eval/eval_report.h"
#include "pipeline/eval/eval_table.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"
#include "pipeline/model/config_json.h"

namespace cotreg {
namespace {

std::string short_name(const std::string& p) {
  const auto k = p.find_last_of('/');
  return k == std::string::npos ? p : p.substr(k + 1);
}

std::string markdown_table(const std::vector<PairReport>& reports, const nlohmann::json& summary, const std::string& command) {
  std::string md = "Command: `" + command + "`\n\n| # | source | target | status | RRE (deg) | RTE (m) | RMSE (m) | IR@10cm | RR e^2 | success (RMSE<0.2) | time (s) |\n"
                   "|---|---|---|---|---|---|---|---|---|---|---|\n";
  char buf[512];
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const PairReport& r = reports[i];
    if (!r.error.empty()) {
      std::snprintf(buf, sizeof buf, "| %zu | %s | %s | error | | | | | | | |\n", i, short_name(r.source).c_str(), short_name(r.target).c_str());
    } else if (r.has_gt) {
      const PairMetrics& m = r.metrics;
      std::string e2 = m.has_info ? std::to_string(m.error2).substr(0, 8) : "";
      std::snprintf(buf, sizeof buf, "| %zu | %s | %s | %s | %.3f | %.4f | %.4f | %.3f | %s | %s | %.3f |\n", i, short_name(r.source).c_str(),
                    short_name(r.target).c_str(), r.status.c_str(), m.rre_deg, m.rte_m, m.rmse_m, m.inlier_ratio, e2.c_str(),
                    m.success_rmse ? "yes" : "no", r.reg.t_total);
    } else {
      std::snprintf(buf, sizeof buf, "| %zu | %s | %s | %s | | | | | | | %.3f |\n", i, short_name(r.source).c_str(), short_name(r.target).c_str(),
                    r.status.c_str(), r.reg.t_total);
    }
    md += buf;
  }
  md += "\nSummary: `" + summary.dump() + "`\n";
  return md;
}

std::string file_stem(const std::string& path) {
  std::string s = short_name(path);
  const auto dot = s.find_last_of('.');
  return dot == std::string::npos ? s : s.substr(0, dot);
}

// --table: every pair once through the model, reused for every #samples and estimator.
int run_table(const std::string& dataset, const std::string& out, int limit, bool json,
              const RegisterCli& reg, const TableArgs& t, const std::string& command_line) {
  const EvalTableOptions o = eval_table_options_of(reg, t);
  const Dataset ds = dataset_open(dataset);
  ::mkdir(out.c_str(), 0755);
  if (!io_is_dir(out)) throw Error(out + ": cannot create the output folder");

  nlohmann::json config = eval_table_config(dataset, reg.model ? reg.model_path : "", o);
  // The model's OT solvers as run (with --ot-override applied): part of the resume identity.
  if (reg.model) {
    const nlohmann::json mc = cotreg_config_to_json(reg.model->config);
    config["model_ot"] = {{"coarse_ot", mc.at("coarse_ot")},
                          {"fine_ot", mc.at("fine_ot")},
                          {"coarse_inner_tol", reg.model->config.coarse_ot.inner_tol},
                          {"fine_inner_tol", reg.model->config.fine_ot.inner_tol}};
    if (!reg.model->config.overlap_marginals) config["model_ot"]["overlap_marginals"] = false;  // absent: default
  }
  EvalRunOptions run;
  run.jsonl = out + "/pairs.jsonl";
  run.fresh = t.fresh;
  run.limit = limit;
  run.progress = [](int done, int total, const std::string& label) { cli_progress(done, total, label); };
  const std::vector<EvalPairRecord> records = eval_table_run(ds, reg.model.get(), o, config, run);

  EvalTableMeta meta;
  meta.model_name = reg.model ? file_stem(reg.model_path) : "";
  meta.dataset = dataset;
  meta.command = command_line;
  const std::vector<EvalGroupSummary> groups = eval_table_summarise(records, o);
  nlohmann::json j = eval_table_json(groups, meta, o);
  const std::string md = eval_table_markdown(groups, meta, o);
  io_write_file_atomic(out + "/table.json", j.dump(1) + "\n");
  io_write_file_atomic(out + "/table.md", md);
  std::cout << md << "\nwrote " << out << "/table.md, table.json and pairs.jsonl (per pair; a rerun resumes from it)\n";
  if (json) std::cout << j.dump() << "\n";  // table.json's object, one line: the last of stdout
  int errors = 0;
  for (const auto& r : records)
    if (!r.error.empty()) {
      ++errors;
      std::cerr << "cotreg eval: pair " << r.index << " (" << r.source << "): " << r.error << "\n";
    }
  if (errors > 0) {
    std::cerr << "cotreg eval: " << errors << " pair(s) failed (see pairs.jsonl)\n";
    return kExitError;
  }
  return kExitOk;
}

}  // namespace

Subcommand cli_add_eval(CLI::App& root) {
  struct Args {
    std::string dataset, out = "cotreg_eval", corr_dir;
    bool json = false;
    int limit = 0;
    RegisterCli reg;
    TableArgs table;
  };
  auto args = std::make_shared<Args>();
  CLI::App* app = root.add_subcommand("eval", "register every pair of DATASET and report per-pair and summary metrics");
  app->add_option("dataset", args->dataset,
                  "a 3dmatch-like folder (pairs.txt + fragments/), an official 3DMatch scene folder (or folder of scenes), "
                  "a ../shared/data folder with pairs.txt, or a pair-list file (docs/cli.md)")->required();
  app->add_option("--out", args->out, "output folder for results.json and results.md")->capture_default_str();
  app->add_option("--limit", args->limit, "evaluate only the first N pairs (0 = all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app->add_option("--save-corr-dir", args->corr_dir,
                  "write each pair's putative matches as <dir>/pair_<i>.npy (K x 6 float32; "
                  "float64 for clouds far from their origin)");
  app->add_flag(
      "--json", args->json,
      "print the summary as one JSON line (last line of stdout; --table: table.json's object)");
  app->add_flag("--table", args->table.table,
                "the paper's Tables 1 and 2: IR / FMR / RR per #samples and estimator, model and pose times; writes "
                "<out>/table.md, table.json and pairs.jsonl (resumable). Runs the model once per pair (docs/cli.md)");
  app->add_option("--samples-list", args->table.samples, "--table: the #samples n (top n by confidence)")
      ->delimiter(',')->capture_default_str();
  app->add_option("--matchers", args->table.matchers, "--table: learned rows (with --model): cot, mnn, cot-pm, cot-mnn, mnn-cot (coarse level from the first, fine from the second)")
      ->delimiter(',')->check(CLI::IsMember({"cot", "mnn", "cot-pm", "cot-mnn", "mnn-cot"}))->capture_default_str();
  app->add_option("--estimators", args->table.estimators,
                  "--table: ransac (RANSAC-50k at --corr-distance), svd (weighted SVD), lgr (local-to-global, learned "
                  "rows only, at --lgr-radius)")
      ->delimiter(',')->check(CLI::IsMember({"ransac", "svd", "lgr"}))->capture_default_str();
  app->add_option("--coarse-radius", args->table.coarse_radius,
                  "--table: a coarse match is correct when its superpoints are within this distance (m) under the ground "
                  "truth; 0 = the model's superpoint voxel")->capture_default_str();
  app->add_flag("--no-fpfh", args->table.no_fpfh, "--table: leave out the FPFH row");
  app->add_flag("--fresh", args->table.fresh, "--table: start over instead of resuming from <out>/pairs.jsonl");
  args->reg.add_to(app);
  return {app, [args](const std::string& command_line) {
            // The table's RANSAC runs at --corr-distance on every row, FPFH's too.
            args->reg.corr_distance_for_fpfh = args->table.table;
            args->reg.finalize();
            if (args->table.table)
              return run_table(args->dataset, args->out, args->limit, args->json, args->reg,
                               args->table, command_line);
            // --table runs an FPFH row beside the model and uses its flags; this does not.
            args->reg.refuse_fpfh_only();
            const Dataset ds = dataset_open(args->dataset);
            std::size_t n = ds.pairs.size();
            if (args->limit > 0) n = std::min<std::size_t>(n, args->limit);
            if (n == 0) throw Error(args->dataset + ": the dataset has no pairs");
            // Both folders are made and checked before the first pair, not found unusable after the
            // last.
            ::mkdir(args->out.c_str(), 0755);
            io_check_output_path(args->out + "/results.json", "--out");
            if (!args->corr_dir.empty()) {
              ::mkdir(args->corr_dir.c_str(), 0755);
              io_check_output_path(args->corr_dir + "/pair_0.npy", "--save-corr-dir");
            }
            std::vector<PairReport> reports;
            std::vector<ThreeDMatchPairOutcome> outcomes;
            int errors = 0, ok = 0, with_gt = 0, succ_rmse = 0, succ_kitti = 0;
            double time_sum = 0;
            const auto t0 = std::chrono::steady_clock::now();
            for (std::size_t i = 0; i < n; ++i) {
              const PairEntry& e = ds.pairs[i];
              cli_progress(static_cast<int>(i), static_cast<int>(n), short_name(e.source) + " -> " + short_name(e.target));
              const auto it = ds.info.find({e.scene, e.target_id, e.source_id});
              PairReport r;
              try {
                r = cli_register_entry(e, args->reg, it == ds.info.end() ? nullptr : &it->second);
              } catch (const std::exception& ex) {
                r.source = e.source;
                r.target = e.target;
                r.error = ex.what();
                ++errors;
                std::cerr << "\ncotreg eval: pair " << i << ": " << ex.what() << "\n";
              }
              // A pair with ground truth stays in the recalls' denominators whatever happened
              // to it: an error or no pose is a failure (e^2 = inf, IR 0 for an error).
              const double inf = std::numeric_limits<double>::infinity();
              if (!r.error.empty() && e.has_gt) {
                ++with_gt;
                if (!e.scene.empty())
                  outcomes.push_back(
                      {e.scene, e.target_id, e.source_id, it != ds.info.end(), inf, 0.0});
              }
              if (r.error.empty()) {
                ok += r.ok;
                time_sum += r.reg.t_total;
                if (r.has_gt) {
                  ++with_gt;
                  succ_rmse += r.metrics.success_rmse;
                  succ_kitti += r.metrics.success_kitti;
                  if (!e.scene.empty())
                    outcomes.push_back({e.scene, e.target_id, e.source_id, r.metrics.has_info,
                                        r.ok ? r.metrics.error2 : inf, r.metrics.inlier_ratio});
                }
                if (!args->corr_dir.empty())
                  cli_save_correspondences(args->corr_dir + "/pair_" + std::to_string(i) + ".npy",
                                           r);
              }
              reports.push_back(std::move(r));
            }
            cli_progress(static_cast<int>(n), static_cast<int>(n), "done");
            const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            nlohmann::json summary = {{"dataset", ds.name}, {"layout", ds.layout}, {"pairs", n}, {"errors", errors},
                                      {"registered", ok}, {"with_gt", with_gt}, {"success_rmse20", succ_rmse},
                                      {"success_kitti", succ_kitti}, {"mean_time_s", n - errors ? time_sum / (n - errors) : 0.0},
                                      {"wall_time_s", wall}};
            if (!outcomes.empty()) {
              const RecallSummary rr = metrics_3dmatch_recall(outcomes);
              const RecallSummary fmr = metrics_feature_matching_recall(outcomes);
              summary["rr_official"] = rr.mean_over_scenes;
              summary["rr_counted"] = rr.counted;
              summary["rr_succeeded"] = rr.succeeded;
              summary["fmr"] = fmr.mean_over_scenes;
            }
            nlohmann::json all = {{"command", command_line}, {"summary", summary}, {"pairs", nlohmann::json::array()}};
            for (const auto& r : reports) all["pairs"].push_back(cli_report_json(r));
            io_write_file_atomic(args->out + "/results.json", all.dump(1) + "\n");
            io_write_file_atomic(args->out + "/results.md", markdown_table(reports, summary, command_line));
            std::cout << "wrote " << args->out << "/results.json and results.md\n";
            std::printf("%zu pairs: %d registered, %d with RMSE < 0.2 m (of %d with ground truth), %d errors\n", n, ok, succ_rmse, with_gt, errors);
            if (summary.contains("rr_official"))
              std::printf("official 3DMatch registration recall %.3f (%d of %d counted pairs), FMR %.3f\n", summary["rr_official"].get<double>(),
                          summary["rr_succeeded"].get<int>(), summary["rr_counted"].get<int>(), summary["fmr"].get<double>());
            if (args->json) std::cout << summary.dump() << "\n";
            if (errors > 0) {
              std::cerr << "cotreg eval: " << errors << " pair(s) failed (see results.json)\n";
              return kExitError;
            }
            return kExitOk;
          }};
}

}  // namespace cotreg

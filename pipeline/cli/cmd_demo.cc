// cotreg demo --data DIR: the real 3DMatch pair cloud_bin_6 -> cloud_bin_0 (7-scenes-redkitchen),
// registered by the shipped COTReg weights (models/cotreg-*.bin) and by FPFH + RANSAC, side by side.
#include <algorithm>
#include <cstdio>
#include <iostream>

#include "common/check.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/eval/eval_table.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/transform_text.h"

namespace cotreg {
namespace {

void print_row(const std::string& name, const PairReport& r) {
  const PairMetrics& m = r.metrics;
  std::printf("| %-34s | %-9s | %8.3f | %8.4f | %8.4f | %6.3f | %8.5f | %-10s | %7.2f |\n", name.c_str(), r.status.c_str(), m.rre_deg, m.rte_m,
              m.rmse_m, m.inlier_ratio, m.has_info ? m.error2 : 0.0, !r.ok ? "no pose" : (m.has_info ? m.success_rr : m.success_rmse) ? "yes" : "no",
              r.reg.t_total);
}

}  // namespace

Subcommand cli_add_demo(CLI::App& root) {
  struct Args {
    std::string data = "../shared/data";
    bool json = false;
    RegisterCli reg;
  };
  auto args = std::make_shared<Args>();
  CLI::App* app = root.add_subcommand(
      "demo", "register the real 3DMatch pair cloud_bin_6 -> cloud_bin_0 with the shipped COTReg model and with FPFH + RANSAC, side by side");
  app->add_option("--data", args->data, "the shared data folder (holds 3dmatch/)")->capture_default_str();
  app->add_flag("--json", args->json, "print a JSON summary as the last line");
  args->reg.add_to(app);  // --model FILE overrides the shipped weights
  return {app, [args](const std::string&) {
            RegisterCli& reg = args->reg;
            const bool default_search = reg.model_path.empty();
            if (default_search) reg.model_path = eval_find_shipped_model();
            if (!reg.model_path.empty() && !io_is_file(reg.model_path))
              throw Error(reg.model_path + ": model file not found");
            reg.finalize();
            const Dataset ds = dataset_open(args->data + "/3dmatch");
            const PairEntry* pair = nullptr;
            for (const auto& e : ds.pairs)
              if (e.scene == "7-scenes-redkitchen" && e.source_id == 6 && e.target_id == 0) pair = &e;
            if (!pair) throw Error(args->data + "/3dmatch/pairs.txt: pair (0, 6) of 7-scenes-redkitchen not found");
            const auto it = ds.info.find({pair->scene, 0, 6});
            const Eigen::Matrix<double, 6, 6>* info = it == ds.info.end() ? nullptr : &it->second;
            std::cout << "cotreg demo: 3DMatch 7-scenes-redkitchen, cloud_bin_6 -> cloud_bin_0 (a real pair never used in training)\n";
            if (!reg.model)
              std::cout << "no COTReg model file found" << (default_search ? " (looked for models/cotreg-*.bin)" : "")
                        << ": running the FPFH + RANSAC fallback only\n";

            // The FPFH row has no patch groups: under --estimator lgr it runs RANSAC.
            const RegisterOptions fpfh_opts = cli_fpfh_row_options(reg);
            const std::string fpfh_name =
                std::string("FPFH + ") + estimator_name(fpfh_opts.estimator);
            std::cout << "\n== " << fpfh_name << " (voxel " << reg.opts.voxel << " m"
                      << (fpfh_opts.estimator != reg.opts.estimator
                              ? "; --estimator lgr needs the learned path's patch groups, which "
                                "FPFH matches lack"
                              : "")
                      << ")\n";
            const PairReport fpfh = cli_register_entry(*pair, fpfh_opts, info);
            cli_print_report(fpfh, std::cout);
            PairReport learned;
            if (reg.model) {
              std::cout << "\n== COTReg (" << reg.model_path << ", matcher " << reg.matcher << ", rotation search "
                        << reg.rotation_search << ") + " << reg.estimator << "\n";
              learned = cli_register_entry(*pair, reg, info);
              cli_print_report(learned, std::cout);
            }
            std::cout << "\nground truth T:\n" << transform_text_format(pair->T) << "\n";
            std::printf("| %-34s | %-9s | %8s | %8s | %8s | %6s | %8s | %-10s | %7s |\n", "method", "status", "RRE deg", "RTE m", "RMSE m",
                        "IR", "e^2", "registered", "time s");
            print_row(fpfh_name, fpfh);
            if (reg.model) print_row("COTReg " + reg.model_path.substr(reg.model_path.find_last_of('/') + 1), learned);
            std::cout << "(registered: official 3DMatch e^2 < 0.04 when gt.info has the pair, else RMSE < 0.2 m)\n";
            if (args->json) {
              nlohmann::json j = {{"fpfh", cli_report_json(fpfh)},
                                  {"fpfh_estimator", estimator_name(fpfh_opts.estimator)}};
              if (reg.model) {
                j["cotreg"] = cli_report_json(learned);
                j["model"] = reg.model_path;
                j["rotation_search"] = reg.rotation_search;
              }
              std::cout << j.dump() << "\n";
            }
            const PairReport& main_result = reg.model ? learned : fpfh;
            return main_result.ok ? kExitOk : kExitNotRegistered;
          }};
}

}  // namespace cotreg

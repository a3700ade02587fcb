#include "experiments/common/experiment.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>

#include "common/check.h"
#include "common/parallel.h"
#include "common/process_init.h"
#include "nn/checkpoint.h"
#include "pipeline/eval/eval_experiment.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/file_util.h"

namespace cotreg {

namespace fs = std::filesystem;

namespace {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

std::string items_path(const Experiment& e) { return experiment_path(e, "items.jsonl"); }

// Reads items.jsonl; a torn last line (killed mid-write) is dropped and the file rewritten, as is
// a second line of a key (a copied or concatenated file: counted twice in a table otherwise).
std::vector<nlohmann::json> items_load(const std::string& path) {
  std::vector<nlohmann::json> items;
  if (!io_is_file(path)) return items;
  const std::string text = io_read_file(path);
  bool dropped = false;
  std::size_t lineno = 0;
  std::set<std::string> keys;
  for (std::string_view line : io_split_lines(text)) {
    ++lineno;
    if (line.empty()) continue;
    nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.is_object() || !j.contains("key") || !j["key"].is_string()) {
      std::cerr << "experiment: " << path << ":" << lineno << ": unreadable item dropped (interrupted write?)\n";
      dropped = true;
      continue;
    }
    if (!keys.insert(j["key"].get<std::string>()).second) {
      std::cerr << "experiment: " << path << ":" << lineno << ": a second item '"
                << j["key"].get<std::string>() << "' dropped (the first is kept)\n";
      dropped = true;
      continue;
    }
    items.push_back(std::move(j));
  }
  if (dropped) {
    std::string out;
    for (const auto& j : items) out += j.dump() + "\n";
    io_write_file_atomic(path, out);
  }
  return items;
}

void mkdirs(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  COTREG_CHECK(!ec && io_is_dir(dir), "experiment: cannot create results folder '" << dir << "': " << ec.message());
}

// Writes run.json; refuses to mix with a previous run of another config (unless --fresh).
void run_json_write(Experiment& e) {
  const std::string path = experiment_path(e, "run.json");
  if (!e.args.fresh && !e.items.empty()) {
    // Items without a readable config beside them cannot be checked against this one: refused,
    // not relabelled with it.
    const nlohmann::json prev = io_is_file(path)
                                    ? nlohmann::json::parse(io_read_file(path), nullptr, false)
                                    : nlohmann::json();
    if (prev.is_discarded() || !prev.is_object() || !prev.contains("config"))
      throw Error(
          "experiment: " + e.dir + " holds " + std::to_string(e.items.size()) + " items but " +
          path +
          (io_is_file(path) ? (prev.is_discarded() ? " is not valid JSON" : " records no config")
                            : " is missing") +
          ": which config computed them cannot be checked; pass --fresh to start over or --out to "
          "write elsewhere");
    // A run.json from before session 34 has no model digest or data folder: those cannot be
    // checked (said once), the rest must match. `make experiments` resumes the committed folders.
    nlohmann::json mine = e.config;
    for (const char* key : {"model_fnv1a", "data"})
      if (!prev["config"].contains(key) && mine.erase(key) > 0)
        std::cerr << e.name << ": " << path << " does not record the " << key
                  << " its items were computed from; resuming on the rest of its config\n";
    if (prev["config"] != mine)
      throw Error("experiment: " + e.dir + " holds " + std::to_string(e.items.size()) +
                  " items of a run with another config (" + prev["config"].dump() +
                  "); pass --fresh to start over or --out to write elsewhere");
  }
  nlohmann::json run = {{"experiment", e.name},
                        {"command", experiment_command_line(e)},
                        {"cwd", fs::current_path().string()},
                        {"git_commit", experiment_git_commit()},
                        {"git_dirty", experiment_git_dirty()},
                        {"config", e.config},
                        {"seed", e.args.seed},
                        {"data_dir", e.args.data_dir},
                        {"model", e.args.model_path},
                        {"full", e.args.full},
                        {"machine", experiment_machine()},
                        {"resumed_items", e.items.size()}};
  io_write_file_atomic(path, run.dump(1) + "\n");
}

}  // namespace

// ---------------------------------------------------------------- facts

// The facts are pipeline/eval/eval_experiment.h's run_facts_*, so experiment_samples and
// experiment_estimators (which write run.json there) record them under the same keys.
std::string experiment_git_commit() { return run_facts_git_commit(); }

bool experiment_git_dirty() { return run_facts_git_dirty(); }

nlohmann::json experiment_machine() { return run_facts_machine(); }

std::string experiment_default_model() {
  const fs::path dir = fs::path(COTREG_SOURCE_DIR) / "models";
  std::vector<std::string> found;
  std::error_code ec;
  for (const auto& ent : fs::directory_iterator(dir, ec)) {
    const std::string f = ent.path().filename().string();
    if (f.rfind("cotreg-", 0) == 0 && ent.path().extension() == ".bin") found.push_back(ent.path().string());
  }
  std::sort(found.begin(), found.end());
  return found.empty() ? "" : found.back();
}

std::string experiment_model_name(const std::string& model_path) { return fs::path(model_path).stem().string(); }

std::string experiment_command_line(const Experiment& e) {
  return io_command_line(e.argv);
}

std::string experiment_path(const Experiment& e, const std::string& file) { return (fs::path(e.dir) / file).string(); }

// ---------------------------------------------------------------- items

bool experiment_done(const Experiment& e, const std::string& key) {
  return std::any_of(e.items.begin(), e.items.end(), [&](const nlohmann::json& j) { return j["key"] == key; });
}

namespace {
void mark_used(Experiment& e, const std::string& key) {
  if (std::find(e.used.begin(), e.used.end(), key) == e.used.end()) e.used.push_back(key);
}
}  // namespace

const nlohmann::json& experiment_item(Experiment& e, const std::string& key) {
  for (const auto& j : e.items)
    if (j["key"] == key) {
      mark_used(e, key);
      return j;
    }
  throw Error("experiment " + e.name + ": no finished item '" + key + "'");
}

std::vector<nlohmann::json> experiment_run_items(const Experiment& e) {
  std::map<std::string, const nlohmann::json*> by_key;  // keys are unique (items_load, append)
  for (const auto& j : e.items) by_key.emplace(j["key"].get<std::string>(), &j);
  std::vector<nlohmann::json> out;
  for (const std::string& key : e.used)
    if (const auto it = by_key.find(key); it != by_key.end()) out.push_back(*it->second);
  return out;
}

void experiment_append(Experiment& e, const std::string& key, nlohmann::json item) {
  COTREG_CHECK(item.is_object(), "experiment_append: item must be a JSON object");
  COTREG_CHECK(!experiment_done(e, key), "experiment_append: item '" << key << "' is already finished");
  item["key"] = key;
  const std::string line = item.dump() + "\n";
  const std::string path = items_path(e);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  COTREG_CHECK(fd >= 0, "experiment: cannot open " << path << " for appending (" << std::strerror(errno) << ")");
  int why = 0;
  for (std::size_t done = 0; done < line.size() && why == 0;) {  // a short write is retried: the next one says why
    const ssize_t n = ::write(fd, line.data() + done, line.size() - done);
    if (n > 0) done += static_cast<std::size_t>(n);
    else if (n < 0 && errno != EINTR) why = errno;
    else if (n == 0) why = EIO;
  }
  ::fsync(fd);
  ::close(fd);
  // A torn line is dropped when the run resumes (items_load).
  COTREG_CHECK(why == 0, "experiment: cannot append item '" << key << "' to " << path << " (" << std::strerror(why) << ")");
  e.items.push_back(std::move(item));
  mark_used(e, key);
}

void experiment_progress(const Experiment& e, const std::string& label) {
  const int done = static_cast<int>(e.items.size());
  const double el = now_s() - e.started_s;
  char extra[96];
  std::snprintf(extra, sizeof extra, " (%.0f s)", el);
  cli_progress(done, std::max(e.total, done), label + extra);
}

// ---------------------------------------------------------------- outputs

void experiment_write_results(const Experiment& e, const std::string& markdown, const nlohmann::json& summary) {
  const std::string commit = experiment_git_commit();
  std::string md = "<!-- written by experiments/" + e.name + " ; regenerate with the command below -->\n\n" + markdown;
  md += "\n---\nCommand: `" + experiment_command_line(e) + "`  \nCommit: `" + commit +
        (experiment_git_dirty() ? " (dirty)" : "") + "`, date " + run_facts_utc_now() + ", seed " +
        std::to_string(e.args.seed) +
        ". Machine and config: `run.json`; per-item results: `items.jsonl`.\n";
  const std::vector<nlohmann::json> items = experiment_run_items(e);
  int resumed = 0;  // of this run's items, those loaded from items.jsonl
  const std::set<std::string> used(e.used.begin(), e.used.end());
  for (int k = 0; k < e.resumed; ++k)
    resumed += used.count(e.items[k]["key"].get<std::string>()) > 0;
  if (resumed > 0)
    md += "This invocation resumed " + std::to_string(resumed) + " of " +
          std::to_string(items.size()) +
          " items from `items.jsonl` (computed by earlier invocations of the same config).\n";
  if (items.size() < e.items.size())
    md += "`items.jsonl` also holds " + std::to_string(e.items.size() - items.size()) +
          " items this invocation did not ask for (another --limit, or pairs no longer in the "
          "data): kept for a "
          "later run, in no table here.\n";
  io_write_file_atomic(experiment_path(e, "results.md"), md);
  const nlohmann::json all = {{"experiment", e.name}, {"summary", summary}, {"items", items}};
  io_write_file_atomic(experiment_path(e, "results.json"), all.dump(1) + "\n");
}

// ---------------------------------------------------------------- main

std::string experiment_default_out_dir(const ExperimentDef& def, bool full) {
  return (fs::path(COTREG_SOURCE_DIR) / "experiments" / "results" /
          ((def.folder.empty() ? def.name : def.folder) + (full ? "_full" : "")))
      .string();
}

int experiment_main(int argc, char** argv, const ExperimentDef& def) {
  ignore_file_size_signal();  // a write past `ulimit -f` fails with a message
                              // (common/process_init.h)
  COTREG_CHECK(!def.name.empty() && def.run, "experiment_main: name and run are required");
  Experiment e;
  e.name = def.name;
  e.argv.assign(argv, argv + argc);
  e.args.data_dir = COTREG_DATA_DIR;
  e.args.model_path = experiment_default_model();
  CLI::App app{def.description.empty() ? def.name : def.description};
  app.add_option("--data", e.args.data_dir, "data folder (../shared/data layout)")->capture_default_str();
  app.add_option("--model", e.args.model_path,
                 "trained COTReg model for the learned rows (default: the last models/cotreg-*.bin "
                 "in name order)")
      ->capture_default_str();
  const std::string folder = def.folder.empty() ? def.name : def.folder;
  app.add_option("--out", e.args.out_dir,
                 "results folder (default experiments/results/" + folder + ", " + folder +
                     "_full with --full)");
  app.add_flag("--full", e.args.full, "full scale (default: CPU-friendly small scale)");
  app.add_option("--limit", e.args.limit, "at most N items (0 = the scale's default)")->capture_default_str();
  app.add_option("--seed", e.args.seed, "seed of every random choice")->capture_default_str();
  app.add_flag("--fresh", e.args.fresh, "drop finished items and start over");
  app.add_option("--threads", e.args.threads, "OpenMP threads (0 = OMP_NUM_THREADS / all)")->capture_default_str();
  if (def.add_options) def.add_options(app);
  if (const std::optional<int> code = cli_parse(app, argc, argv))
    return *code;  // --help 0, else kExitUsage
  try {
    COTREG_CHECK(e.args.limit >= 0, "--limit must be >= 0");
    set_thread_count(e.args.threads);
    if (e.args.out_dir.empty()) e.args.out_dir = experiment_default_out_dir(def, e.args.full);
    e.dir = e.args.out_dir;
    COTREG_CHECK(io_is_dir(e.args.data_dir), "--data: no such folder '" << e.args.data_dir << "'");
    e.config = def.config ? def.config() : nlohmann::json::object();
    e.config["full"] = e.args.full;
    e.config["limit"] = e.args.limit;
    e.config["seed"] = e.args.seed;
    e.config["model"] = fs::path(e.args.model_path).filename().string();
    // What the items were computed from, so a resume cannot credit them to other inputs: the
    // model's bytes (every trained run writes model.bin; a retrain overwrites it) and the data
    // folder (as given, lexically normalised: the same relative path in another clone matches).
    if (io_is_file(e.args.model_path))
      e.config["model_fnv1a"] = nn::fnv1a64_hex(io_read_file(e.args.model_path));
    e.config["data"] = fs::path(e.args.data_dir).lexically_normal().string();
    mkdirs(e.dir);
    const FolderLock lock = io_lock_folder(e.dir, "experiment " + e.name);  // one run appends to items.jsonl
    if (e.args.fresh) std::remove(items_path(e).c_str());
    e.items = items_load(items_path(e));
    e.resumed = static_cast<int>(e.items.size());
    run_json_write(e);
    if (!e.items.empty()) std::cerr << e.name << ": resuming, " << e.items.size() << " item(s) already done in " << items_path(e) << "\n";
    e.started_s = now_s();
    return def.run(e);
  } catch (const std::exception& ex) {
    std::cerr << "\n" << def.name << ": error: " << ex.what() << "\n";
    return kExitError;
  }
}

// ---------------------------------------------------------------- registration rows

Method method_fpfh(const std::string& name, double voxel, uint64_t seed) {
  Method m;
  m.name = name;
  m.reg.opts.voxel = voxel;
  m.reg.opts.ransac.max_iterations = 50000;
  m.reg.opts.ransac.seed = seed;
  m.reg.finalize();
  return m;
}

Method method_learned(const std::string& name, const std::string& model_path, int samples, double corr_distance,
                      double data_voxel, uint64_t seed, const std::string& rotation_search) {
  COTREG_CHECK(!model_path.empty() && io_is_file(model_path), "--model: no model file '" << model_path << "'");
  COTREG_CHECK(data_voxel >= 0 && std::isfinite(data_voxel), "learned method: data_voxel must be >= 0, got " << data_voxel);
  Method m;
  m.name = name;
  m.reg.model_path = model_path;
  m.reg.num_samples = samples;
  m.reg.corr_distance = corr_distance;
  m.reg.opts.ransac.max_iterations = 50000;
  m.reg.opts.ransac.seed = seed;
  COTREG_CHECK(!rotation_search.empty(), "learned method: rotation_search must be named (none for one pass)");
  m.reg.rotation_search = rotation_search;  // empty would take the model file's stored search (73 passes for v2ts's plane)
  m.reg.data_voxel =
      data_voxel;  // finalize() loads the model, sets reg.scale and scales the distances
  m.reg.finalize();
  return m;
}

void experiment_add_rotation_search_option(CLI::App& app, std::string* name) {
  app.add_option("--rotation-search", *name,
                 "learned rows: test-time rotation search (none = one forward pass, the paper's protocol; t12, o24, i60, "
                 "plane: as `cotreg register --rotation-search`, that many passes per pair)")
      ->check(CLI::IsMember({"none", "t12", "o24", "i60", "plane"}))
      ->capture_default_str();
}

std::string experiment_rotation_search_suffix(const std::string& name) {
  return name == "none" ? std::string() : " + " + name + " rotation search";
}

PairReport experiment_register(const Method& m, const PointCloud& source, const PointCloud& target, const Eigen::Matrix4d& T_gt) {
  return cli_register_clouds({source, Eigen::Vector3d::Zero()}, {target, Eigen::Vector3d::Zero()},
                             m.reg, &T_gt, nullptr);
}

nlohmann::json experiment_pair_json(const PairReport& r) {
  std::vector<double> T(16);
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) T[a * 4 + b] = r.T(a, b);
  const RegisterResult& g = r.reg;
  return {{"ok", r.ok},
          {"status", r.status},
          {"T", T},
          {"rre_deg", r.metrics.rre_deg},
          {"rte_m", r.metrics.rte_m},
          {"rmse_m", r.metrics.rmse_m},
          {"inlier_ratio_10cm", r.metrics.inlier_ratio},
          {"n_matches", g.matches.corr.size()},
          {"n_src_down", g.src.down.size()},
          {"n_tgt_down", g.tgt.down.size()},
          {"t_features_s", g.src.t_downsample + g.tgt.t_downsample + g.src.t_normals + g.tgt.t_normals + g.src.t_features + g.tgt.t_features},
          {"t_match_s", g.t_match},
          {"t_estimate_s", g.t_estimate},
          {"t_total_s", g.t_total}};
}

std::vector<nlohmann::json> experiment_register_pairs(
    Experiment& e, const std::vector<ExperimentPair>& pairs, const std::vector<Method>& methods,
    const std::function<bool(double, double)>& success) {
  e.total = static_cast<int>(pairs.size() * methods.size());
  std::vector<nlohmann::json> out;
  for (const ExperimentPair& p : pairs) {
    bool loaded = false;
    PointCloud src, tgt;
    for (const Method& m : methods) {
      const std::string key = m.name + "|" + p.key;
      if (experiment_done(e, key)) {
        out.push_back(experiment_item(e, key));
        continue;
      }
      experiment_progress(e, key);
      if (!loaded) p.load(&src, &tgt), loaded = true;
      const PairReport r = experiment_register(m, src, tgt, p.T);
      nlohmann::json j = experiment_pair_json(r);
      j["method"] = m.name;
      j["pair"] = p.key;
      // No pose is a failure, however close the identity left in T is (as cotreg eval has it).
      j["success"] = r.ok && success(r.metrics.rre_deg, r.metrics.rte_m);
      for (const auto& [k, v] : p.info.items()) j[k] = v;
      experiment_append(e, key, j);
      out.push_back(e.items.back());
    }
  }
  experiment_progress(e, "done");
  std::cerr << "\n";
  return out;
}

std::vector<RecallRow> experiment_recall(const std::vector<nlohmann::json>& items, const std::string& group, bool also_all) {
  std::map<std::pair<std::string, std::string>, RecallRow> rows;
  for (const auto& j : items) {
    std::vector<std::string> groups = {j.at(group).get<std::string>()};
    if (also_all) groups.push_back("all pairs");
    for (const std::string& g : groups) {
      RecallRow& r = rows[{g, j.at("method").get<std::string>()}];
      r.group = g, r.method = j.at("method").get<std::string>();
      ++r.pairs;
      r.mean_time_s += j.at("t_total_s").get<double>();
      if (j.at("success").get<bool>()) {
        ++r.successes;
        r.mean_rre_deg += j.at("rre_deg").get<double>();
        r.mean_rte_m += j.at("rte_m").get<double>();
      }
    }
  }
  std::vector<RecallRow> out;
  for (auto& [k, r] : rows) {
    r.rr_percent = 100.0 * r.successes / r.pairs;
    r.mean_time_s /= r.pairs;
    r.mean_rre_deg = r.successes ? r.mean_rre_deg / r.successes : NAN;
    r.mean_rte_m = r.successes ? r.mean_rte_m / r.successes : NAN;
    out.push_back(r);
  }
  return out;
}

nlohmann::json experiment_recall_json(const std::vector<RecallRow>& rows) {
  nlohmann::json out = nlohmann::json::array();
  auto num = [](double v) { return std::isnan(v) ? nlohmann::json() : nlohmann::json(v); };
  for (const RecallRow& r : rows)
    out.push_back({{"group", r.group}, {"method", r.method}, {"pairs", r.pairs}, {"successes", r.successes},
                   {"rr_percent", r.rr_percent}, {"mean_rre_deg_successes", num(r.mean_rre_deg)},
                   {"mean_rte_m_successes", num(r.mean_rte_m)}, {"mean_time_s", r.mean_time_s}});
  return out;
}

// ---------------------------------------------------------------- formatting

std::string fmt(double v, int decimals) {
  if (std::isnan(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string md_table(const std::vector<std::string>& header, const std::vector<std::vector<std::string>>& rows) {
  auto line = [](const std::vector<std::string>& cells) {
    std::string s = "|";
    for (const std::string& c : cells) s += " " + c + " |";
    return s + "\n";
  };
  std::string md = line(header) + "|";
  for (std::size_t k = 0; k < header.size(); ++k) md += "---|";
  md += "\n";
  for (const auto& r : rows) {
    COTREG_CHECK(r.size() == header.size(), "md_table: a row has " << r.size() << " cells, the header " << header.size());
    md += line(r);
  }
  return md;
}

}  // namespace cotreg

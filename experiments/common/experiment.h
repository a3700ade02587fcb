// The experiments framework (issue 7): one binary per paper table, each writing
// experiments/results/<name>/ with
//   results.md    the table in the paper's layout, the paper's numbers beside ours, + the command
//   results.json  the summary figures (experiment-specific) + every item
//   items.jsonl   one JSON line per finished item (pair, setting, ...): an interrupted run resumes
//                 from here and redoes only the missing items
//   run.json      exact command line, git commit (+ dirty flag), config, seed, machine facts
//   *.png         plots (pipeline/io/plot.h)
//
// A minimal experiment:
//
//   int main(int argc, char** argv) {
//     ExperimentDef def;
//     def.name = "lidar";
//     def.description = "KITTI protocol (Table 3)";
//     def.add_options = [&](CLI::App& app) { app.add_option("--voxel", voxel); };
//     def.config = [&] { return nlohmann::json{{"voxel", voxel}}; };
//     def.run = [&](Experiment& e) {
//       for (const Item& it : items) {
//         if (experiment_done(e, it.key)) continue;       // resumed
//         experiment_progress(e, it.key);
//         experiment_append(e, it.key, evaluate(it));      // crash-safe after this line
//       }
//       const nlohmann::json summary = summarise(experiment_items(e));   // from the JSONL lines
//       experiment_write_results(e, markdown, summary);
//       return 0;
//     };
//     return experiment_main(argc, argv, def);
//   }
//
// Common flags (experiment_main): --data DIR (default: COTREG_DATA_DIR, ../shared/data at
// configure time), --model FILE (default: the last models/cotreg-*.bin in name order), --full (full
// scale; default a CPU-friendly small scale), --limit N, --seed S, --out DIR (default
// experiments/results/<name> in the source tree, <name>_full with --full), --fresh (drop
// finished items), --threads N.
// A results folder whose run.json holds a different config is refused unless --fresh is given,
// so items of different settings never mix.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/cli/cli_common.h"

namespace cotreg {

struct ExperimentArgs {
  std::string data_dir;     // default COTREG_DATA_DIR
  std::string model_path;   // default experiment_default_model()
  std::string out_dir;      // default <source>/experiments/results/<name or folder> (+ "_full" with --full)
  bool full = false;        // full scale (every pair / setting); default small scale
  int limit = 0;            // at most N items (0 = the scale's default)
  uint64_t seed = 0;        // every random choice of the experiment derives from it
  bool fresh = false;       // start over: drop items.jsonl
  int threads = 0;          // OpenMP threads (0 = OMP_NUM_THREADS / all)
};

struct Experiment {
  std::string name;
  std::string dir;  // the results folder
  ExperimentArgs args;
  nlohmann::json config;   // the experiment's own settings (recorded in run.json)
  std::vector<std::string> argv;
  // Finished items in file order: {"key": ..., ...}; loaded from items.jsonl at start.
  std::vector<nlohmann::json> items;
  // The keys this invocation appended or took (experiment_item, experiment_register_pairs), in
  // that order: its tables and results.json are made of these (experiment_run_items).
  std::vector<std::string> used;
  int resumed = 0;         // items already finished when this invocation started
  int total = 0;           // set by the experiment for the progress line (0 = unknown)
  double started_s = 0;
};

struct ExperimentDef {
  std::string name;         // results/<name>, also the binary's description header
  std::string folder;       // results/<folder> instead, when set (ablation: its retrained-pair runs)
  std::string description;
  std::function<void(CLI::App&)> add_options;  // the experiment's own flags (may be empty)
  std::function<nlohmann::json()> config;      // its settings after parsing (may be empty)
  std::function<int(Experiment&)> run;         // the exit code
};

// experiments/results/<folder or name>, with "_full" for --full: full-scale runs get their own
// folder, so they never resume into (or are refused by) the small-scale one.
std::string experiment_default_out_dir(const ExperimentDef& def, bool full);

// Parses the flags, opens the results folder (writes run.json, loads items.jsonl), runs.
// cotreg::Error and other exceptions → message on stderr, exit code 1; bad flags → 2. SIGXFSZ is
// ignored first (common/process_init.h): a write past `ulimit -f` is an error with a message.
int experiment_main(int argc, char** argv, const ExperimentDef& def);

// ---- items (resume)
bool experiment_done(const Experiment& e, const std::string& key);
// The finished item with `key` (throws cotreg::Error if there is none); marks it used.
const nlohmann::json& experiment_item(Experiment& e, const std::string& key);
// The items of this invocation (e.used, in order): items.jsonl may hold more (another --limit, a
// pair no longer in the data folder), kept for a later run but in no table of this one.
std::vector<nlohmann::json> experiment_run_items(const Experiment& e);
// Appends {"key": key, ...item} to items.jsonl (one write + fsync) and to e.items.
void experiment_append(Experiment& e, const std::string& key, nlohmann::json item);
// Progress line on stderr: "[====>   ] done/total key (elapsed, ETA)".
void experiment_progress(const Experiment& e, const std::string& label);

// ---- outputs
// Writes results.md (with a header naming the command, commit and date, then `markdown`) and
// results.json ({"summary": summary, "items": experiment_run_items(e)}) atomically.
void experiment_write_results(const Experiment& e, const std::string& markdown, const nlohmann::json& summary);
std::string experiment_path(const Experiment& e, const std::string& file);  // dir/file

// ---- facts and defaults
std::string experiment_git_commit();       // HEAD of the source tree ("unknown" without git)
bool experiment_git_dirty();               // uncommitted changes to tracked files outside experiments/results/
nlohmann::json experiment_machine();       // nproc, cpu model, hostname, uname, load, date (UTC)
std::string experiment_default_model();    // last <source>/models/cotreg-*.bin by name ("" if none)
std::string experiment_model_name(const std::string& model_path);  // its file stem: "cotreg-cpu-wide-v2ts"
std::string experiment_command_line(const Experiment& e);  // shell-quoted argv

// ---- registration rows (a "method" = a table row: FPFH+RANSAC or the learned model)
struct Method {
  std::string name;   // row label, e.g. "FPFH + RANSAC (ours)"
  RegisterCli reg;    // the same options `cotreg eval` takes; finalize() is called by method_*
                      // (reg.scale: the clouds are multiplied by it first, the pose mapped back)
};
// FPFH + RANSAC-50k at `voxel` (Open3D semantics, radii relative to the voxel).
Method method_fpfh(const std::string& name, double voxel, uint64_t seed);
// The learned model with RANSAC on its matches (`samples` top-n, 0 = all; inlier distance
// `corr_distance` in metres of the data). data_voxel > 0 feeds the model clouds scaled by
// its first_voxel / data_voxel, so that its voxels see data_voxel of the data (e.g. 0.30 for 30 cm
// LiDAR voxels on the 5 cm model; every RANSAC distance is scaled with them); 0 = the clouds as given.
// rotation_search: "none" (default) is one forward pass per pair, the paper's protocol, whatever
// search the model file stores; t12 / o24 / i60 / plane run that test-time search
// (pipeline/model/rotation_search.h).
Method method_learned(const std::string& name, const std::string& model_path, int samples, double corr_distance,
                      double data_voxel, uint64_t seed, const std::string& rotation_search = "none");
// `--rotation-search` for an experiment's learned rows, into *name (default "none").
void experiment_add_rotation_search_option(CLI::App& app, std::string* name);
// What a learned row's method name gets appended for that search: "" for none, else e.g.
// " + plane rotation search" (item keys, and so resumed runs, stay apart).
std::string experiment_rotation_search_suffix(const std::string& name);

// Registers source → target with `m` (the clouds already read) and evaluates against T_gt
// (no ground truth reaches the estimator). RRE/RTE/RMSE are in the original (unscaled) frame.
PairReport experiment_register(const Method& m, const PointCloud& source, const PointCloud& target,
                               const Eigen::Matrix4d& T_gt);
// The per-pair figures every experiment stores: ok, status, T, rre_deg, rte_m, rmse_m,
// inlier_ratio (at `ir_threshold` in metres), n_matches, times (s).
nlohmann::json experiment_pair_json(const PairReport& r);

// One pair for experiment_register_pairs. `load` reads (and prepares) both clouds; it runs once,
// only if some method still has the pair to do. `info` is copied into every item of the pair.
struct ExperimentPair {
  std::string key;  // stable across runs; items are keyed "<method name>|<pair key>"
  std::function<void(PointCloud* source, PointCloud* target)> load;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // ground truth, source → target
  nlohmann::json info = nlohmann::json::object();
};
// Registers every unfinished (pair, method) with a progress line, appending one item each:
// experiment_pair_json + {"method", "pair", "success": ok && success(rre_deg, rte_m)} + info
// (no pose is no success). Sets e.total. Returns the items of every (pair, method), resumed or
// new, in (pair, method) order: the table's items.
std::vector<nlohmann::json> experiment_register_pairs(
    Experiment& e, const std::vector<ExperimentPair>& pairs, const std::vector<Method>& methods,
    const std::function<bool(double rre_deg, double rte_m)>& success);

// Registration recall over items grouped by (items[group], items["method"]): successes / pairs,
// mean RRE (deg) / RTE (m) over the successes (NaN if none), mean time.
struct RecallRow {
  std::string group, method;
  int pairs = 0, successes = 0;
  double rr_percent = 0, mean_rre_deg = 0, mean_rte_m = 0, mean_time_s = 0;
};
// `also_all` adds a group "all pairs" per method. Rows sorted by (group, method).
std::vector<RecallRow> experiment_recall(const std::vector<nlohmann::json>& items, const std::string& group, bool also_all);
nlohmann::json experiment_recall_json(const std::vector<RecallRow>& rows);

// ---- small formatting helpers for results.md
std::string fmt(double v, int decimals);  // "%.*f", "-" for NaN
// A Markdown table: header row, separator, rows.
std::string md_table(const std::vector<std::string>& header, const std::vector<std::vector<std::string>>& rows);

}  // namespace cotreg

// The shared driver of experiments/samples and experiments/estimators (issue 7): one resumable
// eval_table run on a dataset, written to a results folder as
//   pairs.jsonl  per-pair records (a rerun resumes; --fresh starts over)
//   table.json   every figure of Tables 1 and 2 (and the paper's)
//   table.md     both tables
//   run.json     command, git commit (+ dirty flag), config, seed, machine facts, wall time: the
//                keys experiments/common's run.json has (one schema, run_facts_* below)
// Each experiment then adds its own figure and results.md.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/eval/eval_report.h"
#include "pipeline/eval/eval_table.h"

namespace cotreg {

struct EvalExperimentArgs {
  std::string name;  // "samples", "estimators"
  std::string data;   // dataset, or a data root holding 3dmatch/ (its 3DMatch and 3DLoMatch pairs); default COTREG_DATA_DIR
  std::string model;  // default: eval_find_shipped_model()
  std::string out;    // default: eval_experiment_default_out(name, full)
  int limit = 0;      // first N pairs (0 = all)
  bool fresh = false;
  bool full = false;  // full scale: RANSAC runs all its iterations (confidence 1, as the peers'
                      // Open3D calls)
  int threads = 0;
};

// ---- the facts every experiment's run.json records, under the same keys (this driver's and
// experiments/common's writer; before session 35 this one wrote commit / dirty / machine.cpu /
// machine.hardware_threads where the other wrote git_commit / git_dirty / machine.cpu_model /
// machine.nproc).
std::string run_facts_git_commit();  // HEAD of the source tree ("unknown" without git)
bool run_facts_git_dirty();          // tracked files differ from it (outside experiments/results/)
// nproc, hardware_concurrency, omp_threads, cpu_model, hostname, uname, load_average, date_utc.
nlohmann::json run_facts_machine();
std::string run_facts_utc_now();  // "2026-12-25T09:44:00Z"

// <source>/experiments/results/<name>, with "_full" for --full, as experiments/common's
// experiment_default_out_dir: a full-scale run (another RANSAC, so another resume identity) never
// resumes into, or is refused by, the small-scale folder.
std::string eval_experiment_default_out(const std::string& name, bool full);

// --data, --model, --out, --limit, --fresh, --full, --threads, --max-iterations, --seed.
void eval_experiment_add_options(CLI::App& app, EvalExperimentArgs* args, EvalTableOptions* opts);

struct EvalExperimentRun {
  EvalExperimentArgs args;  // with the defaults resolved
  EvalTableOptions opts;
  std::vector<EvalPairRecord> records;
  std::vector<EvalGroupSummary> groups;
  EvalTableMeta meta;
};

// Resolves the defaults, runs (or resumes) the evaluation with a progress line on stderr and
// writes the four files above. `command` is recorded as given. Throws cotreg::Error.
EvalExperimentRun eval_experiment_run(EvalExperimentArgs args, EvalTableOptions opts,
                                      const std::string& command);

// Writes and prints <out>/results.md: `title`, the command to regenerate, `figures` (Markdown),
// then Table 1 and/or 2 (EvalTables). Returns 0, or 1 when a pair failed.
int eval_experiment_report(const EvalExperimentRun& run, const std::string& title,
                           const std::string& figures, int tables);

// An experiment's main(): runs `body`; an exception becomes "<name>: error: ..." and exit code 1.
// SIGXFSZ is ignored first (common/process_init.h): a write past `ulimit -f` is such an error.
int eval_experiment_main(const char* name, const std::function<int()>& body);

}  // namespace cotreg

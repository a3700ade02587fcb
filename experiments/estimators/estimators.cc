// experiments/estimators: RANSAC-50k vs weighted SVD on the same correspondences: RR and model /
// pose / total time per pair (the paper's Table 2), with two figures.
//
//   build/experiment_estimators [--data DIR] [--model FILE] [--out DIR] [--full] [--fresh]
//
// Writes experiments/results/estimators/{results.md, table.md, table.json, run.json, pairs.jsonl,
// rr_by_estimator.png, time_by_estimator.png}. Interrupted runs resume (pairs.jsonl).
#include "experiments/estimators/estimators_figures.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/eval/eval_experiment.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/plot.h"

namespace cotreg {
namespace {

int run_main(int argc, char** argv) {
  EvalExperimentArgs args;
  args.name = "estimators";
  EvalTableOptions opts;
  CLI::App app{
      "experiments/estimators: RANSAC-50k vs weighted SVD, RR and model / pose / total time (the "
      "paper's Table 2)"};
  eval_experiment_add_options(app, &args, &opts);
  // --help: 0; a bad command line: kExitUsage (2), as every cotreg executable (CLI11's own
  // codes, 104-114, before session 35).
  if (const std::optional<int> code = cli_parse(app, argc, argv)) return *code;
  const EvalExperimentRun run = eval_experiment_run(args, opts, io_command_line(argc, argv));
  const EstimatorFigures f = estimators_figures(run.opts, run.meta, run.groups);
  const std::string figures = estimators_write_figures(f, run.args.out);
  return eval_experiment_report(
      run, "Experiment `estimators`: RANSAC-50k vs weighted SVD (paper Table 2)", figures,
      kEvalTable2);
}

}  // namespace
}  // namespace cotreg

int main(int argc, char** argv) {
  return cotreg::eval_experiment_main("experiment_estimators",
                                      [&] { return cotreg::run_main(argc, argv); });
}

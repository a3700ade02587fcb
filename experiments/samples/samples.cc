// experiments/samples: IR / FMR / RR vs #samples (5000 ... 250) on the 3DMatch and 3DLoMatch pairs,
// the paper's Table 1, with the figures RR vs #samples and IR vs #samples per benchmark.
//
//   build/experiment_samples [--data DIR] [--model FILE] [--out DIR] [--full] [--fresh]
//
// Writes experiments/results/samples/{results.md, table.md, table.json, run.json, pairs.jsonl,
// rr_vs_samples_<group>.png, ir_vs_samples_<group>.png}. Interrupted runs resume (pairs.jsonl).

#include "experiments/samples/samples_figures.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/eval/eval_experiment.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/plot.h"

namespace cotreg {
namespace {

int run_main(int argc, char** argv) {
  EvalExperimentArgs args;
  args.name = "samples";
  EvalTableOptions opts;
  CLI::App app{
      "experiments/samples: IR / FMR / RR vs #samples (the paper's Table 1) with RR and IR plots"};
  eval_experiment_add_options(app, &args, &opts);
  app.add_option("--samples-list", opts.samples, "the #samples n")
      ->delimiter(',')
      ->capture_default_str();
  // --help: 0; a bad command line: kExitUsage (2), as every cotreg executable (CLI11's own
  // codes, 104-114, before session 35).
  if (const std::optional<int> code = cli_parse(app, argc, argv)) return *code;
  const EvalExperimentRun run = eval_experiment_run(args, opts, io_command_line(argc, argv));
  std::string figures;
  for (const auto& g : run.groups) {
    if (g.group == "errors" || g.with_gt == 0) continue;
    for (const char* metric : {"rr", "ir"}) {
      const std::string png = std::string(metric) + "_vs_samples_" + g.group + ".png";
      const PlotSpec plot = samples_metric_plot(run.opts, run.meta, g, metric);
      if (plot.series.empty()) continue;
      plot_write_png(plot, run.args.out + "/" + png);
      figures += "![" + std::string(metric) + " vs #samples, " + g.group + "](" + png + ")\n";
    }
  }
  return eval_experiment_report(
      run, "Experiment `samples`: IR / FMR / RR vs #samples (paper Table 1)", figures, kEvalTable1);
}

}  // namespace
}  // namespace cotreg

int main(int argc, char** argv) {
  return cotreg::eval_experiment_main("experiment_samples",
                                      [&] { return cotreg::run_main(argc, argv); });
}

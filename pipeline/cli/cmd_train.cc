// cotreg train --config CONFIG --out DIR [--resume | --fresh] [--max-steps N] [--threads T]
#include <iostream>

#include "common/parallel.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/train/trainer.h"

namespace cotreg {

Subcommand cli_add_train(CLI::App& root) {
  struct Args {
    std::string config, out, data;
    bool resume = false, fresh = false, quiet = false, json = false;
    long long max_steps = -1;
    int threads = 0;
  };
  auto args = std::make_shared<Args>();
  CLI::App* app = root.add_subcommand("train", "train COTReg (docs/training.md): checkpoints, CSV log and model.bin in --out");
  app->add_option("--config", args->config, "training config (JSON), e.g. configs/cpu-small.json")->required();
  app->add_option("--out", args->out, "output folder (checkpoint.bin, model.bin, train_log.csv, config.json)")->required();
  app->add_option("--data", args->data, "override the config's data_dir");
  app->add_flag("--resume", args->resume, "continue from OUT/checkpoint.bin (bit-identical to an uninterrupted run)");
  app->add_flag("--fresh", args->fresh, "start over in an OUT that holds a checkpoint, replacing that run (without --resume or --fresh such an OUT is refused)");
  app->add_option("--max-steps", args->max_steps, "stop after this many optimiser steps in total (-1 = all epochs)")->capture_default_str();
  app->add_option("--threads", args->threads, "OpenMP threads (0 = OMP_NUM_THREADS / all)")->capture_default_str();
  app->add_flag("--quiet", args->quiet, "no progress line");
  app->add_flag("--json", args->json, "print a JSON summary as the last line");
  return {app, [args](const std::string&) {
            set_thread_count(args->threads);
            TrainConfig c = train_config_read(args->config);
            if (!args->data.empty()) c.data_dir = args->data;
            TrainRunOptions o;
            o.out_dir = args->out;
            o.resume = args->resume;
            o.fresh = args->fresh;
            o.max_steps = args->max_steps;
            o.progress = !args->quiet;
            const TrainResult r = train_run(c, o);
            double mean = 0;
            for (const auto& l : r.log) mean += l.loss.total / static_cast<double>(r.log.size());
            std::cout << "trained " << r.steps << " steps (" << r.log.size() << " in this run, " << r.seconds
                      << " s); model: " << r.model_file
                      << (r.model_last_file.empty() ? "" : " (averaged weights; last iterate: " + r.model_last_file + ")")
                      << "; checkpoint: " << r.checkpoint << "\n";
            if (args->json) {
              nlohmann::json j = {{"steps", r.steps}, {"steps_this_run", r.log.size()}, {"seconds", r.seconds},
                                  {"mean_loss_this_run", r.log.empty() ? 0.0 : mean}, {"model", r.model_file},
                                  {"checkpoint", r.checkpoint}};
              if (!r.model_last_file.empty()) j["model_last"] = r.model_last_file;
              std::cout << j.dump() << "\n";
            }
            return kExitOk;
          }};
}

}  // namespace cotreg

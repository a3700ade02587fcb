// cotreg retune MODEL --ot-override JSON --out NEW: the same weights with inference OT settings
// stored in the model's config (pipeline/model/model_io.h), e.g. settings chosen by
// scripts/tune_inference.sh, so `--model NEW` runs them without flags.
#include <iostream>

#include "pipeline/cli/cli_common.h"
#include "pipeline/model/model_io.h"

namespace cotreg {

Subcommand cli_add_retune(CLI::App& root) {
  struct Args {
    std::string model, ot_override, out;
  };
  auto args = std::make_shared<Args>();
  CLI::App* app = root.add_subcommand("retune", "write a model file with the same weights and changed inference OT settings");
  app->add_option("model", args->model, "trained COTReg model file")->required();
  app->add_option("--ot-override", args->ot_override,
                  "JSON as for register/eval --ot-override (coarse_ot / fine_ot: eps, tau, n_inner, n_outer, xi1, xi2; "
                  "overlap_marginals); inner_tol cannot be stored")->required();
  app->add_option("--out", args->out, "output model file (written atomically)")->required();
  return {app, [args]() {
            nlohmann::json j;
            try {
              j = nlohmann::json::parse(args->ot_override);
            } catch (const nlohmann::json::exception& e) {
              throw Error(std::string("--ot-override: not valid JSON: ") + e.what());
            }
            cotreg_model_retune(args->model, j, args->out);
            std::cout << "wrote " << args->out << " (weights of " << args->model << ", OT override " << j.dump() << ")\n";
            return kExitOk;
          }};
}

}  // namespace cotreg

// cotreg retune MODEL [--ot-override JSON] [--rotation-search GROUP] --out NEW: the same weights
// with inference settings stored in the model's config (pipeline/model/model_io.h), e.g. settings
// chosen by scripts/tune_inference.sh, so `--model NEW` runs them without flags.
#include <iostream>

#include "common/check.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/model/model_io.h"

namespace cotreg {

Subcommand cli_add_retune(CLI::App& root) {
  struct Args {
    std::string model, ot_override, rotation_search, out;
  };
  auto args = std::make_shared<Args>();
  CLI::App* app = root.add_subcommand("retune", "write a model file with the same weights and changed inference settings");
  app->add_option("model", args->model, "trained COTReg model file")->required();
  app->add_option("--ot-override", args->ot_override,
                  "JSON as for register/eval --ot-override (coarse_ot / fine_ot: eps, tau, n_inner, n_outer, xi1, xi2; "
                  "overlap_marginals); inner_tol cannot be stored");
  app->add_option("--rotation-search", args->rotation_search,
                  "the test-time rotation search register / eval / demo run with this model when --rotation-search "
                  "is not given (none = the paper's one pass)")
      ->check(CLI::IsMember({"none", "t12", "o24", "i60", "plane"}));
  app->add_option("--out", args->out, "output model file (written atomically)")->required();
  return {app, [args](const std::string&) {
            COTREG_CHECK(!args->ot_override.empty() || !args->rotation_search.empty(),
                         "retune: nothing to change (give --ot-override and/or --rotation-search)");
            nlohmann::json j;  // null: no OT change
            if (!args->ot_override.empty()) {
              try {
                j = nlohmann::json::parse(args->ot_override);
              } catch (const nlohmann::json::exception& e) {
                throw Error(std::string("--ot-override: not valid JSON: ") + e.what());
              }
            }
            cotreg_model_retune(args->model, j, args->out, args->rotation_search);
            std::cout << "wrote " << args->out << " (weights of " << args->model;
            if (!j.is_null()) std::cout << ", OT override " << j.dump();
            if (!args->rotation_search.empty()) std::cout << ", rotation search " << args->rotation_search;
            std::cout << ")\n";
            return kExitOk;
          }};
}

}  // namespace cotreg

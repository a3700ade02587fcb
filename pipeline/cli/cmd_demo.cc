// cotreg demo --data DIR: the real 3DMatch pair cloud_bin_6 -> cloud_bin_0 (7-scenes-redkitchen).
#include <iostream>

#include "common/check.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/transform_text.h"

namespace cotreg {

Subcommand cli_add_demo(CLI::App& root) {
  struct Args {
    std::string data = "../shared/data";
    bool json = false;
    RegisterCli reg;
  };
  auto args = std::make_shared<Args>();
  CLI::App* app = root.add_subcommand("demo", "register the real 3DMatch pair cloud_bin_6 -> cloud_bin_0 and compare with the ground truth");
  app->add_option("--data", args->data, "the shared data folder (holds 3dmatch/)")->capture_default_str();
  app->add_flag("--json", args->json, "print a JSON summary as the last line");
  args->reg.add_to(app);
  return {app, [args]() {
            args->reg.finalize();
            const Dataset ds = dataset_open(args->data + "/3dmatch");
            const PairEntry* pair = nullptr;
            for (const auto& e : ds.pairs)
              if (e.scene == "7-scenes-redkitchen" && e.source_id == 6 && e.target_id == 0) pair = &e;
            if (!pair) throw Error(args->data + "/3dmatch/pairs.txt: pair (0, 6) of 7-scenes-redkitchen not found");
            const auto it = ds.info.find({pair->scene, 0, 6});
            std::cout << "cotreg demo: " << (args->reg.model ? "COTReg (" + args->reg.model_path + ")" : std::string("FPFH")) << " + " << args->reg.estimator << " on 3DMatch 7-scenes-redkitchen, cloud_bin_6 -> cloud_bin_0\n";
            const PairReport r = cli_register_entry(*pair, args->reg, it == ds.info.end() ? nullptr : &it->second);
            cli_print_report(r, std::cout);
            std::cout << "ground truth T:\n" << transform_text_format(pair->T);
            if (args->json) std::cout << cli_report_json(r).dump() << "\n";
            return r.ok ? kExitOk : kExitNotRegistered;
          }};
}

}  // namespace cotreg

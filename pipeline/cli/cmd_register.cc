// cotreg register SRC TGT: one pair, prints the pose and a summary (errors with --gt).
#include <iostream>

#include "common/check.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/transform_text.h"

namespace cotreg {

Subcommand cli_add_register(CLI::App& root) {
  struct Args {
    std::string source, target, gt, out, save_corr;
    bool json = false;
    RegisterCli reg;
  };
  auto args = std::make_shared<Args>();
  CLI::App* app = root.add_subcommand("register", "register SRC into TGT (.ply/.pcd/.npy/.bin) and print the 4x4 source->target pose");
  app->add_option("source", args->source, "source cloud")->required();
  app->add_option("target", args->target, "target cloud")->required();
  app->add_option("--gt", args->gt, "ground truth (4 rows of 4 numbers or 16 numbers, p_target = T p_source): adds RRE/RTE/RMSE/IR");
  CLI::Option* out =
      app->add_option("--out", args->out, "write the estimated 4x4 to this text file (atomically)");
  CLI::Option* save_corr = app->add_option(
      "--save-corr", args->save_corr,
      "write the putative matches as a K x 6 .npy [src xyz | tgt xyz] in the files' "
      "frames (float32; float64 for clouds far from their origin)");
  app->add_flag("--json", args->json, "print a JSON summary as the last line");
  args->reg.add_to(app);
  return {app, [args, out, save_corr](const std::string&) {
            // Outputs are checked before the work (a registration can take minutes), inputs by
            // their readers; neither output may be an input or the other output (under any
            // spelling, also before either exists). A flag given an empty value is refused, not
            // ignored.
            std::vector<NamedPath> inputs = {{"the source cloud", args->source}, {"the target cloud", args->target}};
            if (!args->gt.empty()) inputs.push_back({"the --gt file", args->gt});
            if (!args->reg.model_path.empty())
              inputs.push_back({"the --model file", args->reg.model_path});
            if (out->count() > 0) io_check_output_path(args->out, "--out", inputs);
            if (save_corr->count() > 0) {
              io_check_output_path(args->save_corr, "--save-corr", inputs);
              COTREG_CHECK(out->count() == 0 || !io_same_path(args->save_corr, args->out),
                           "--save-corr " << args->save_corr << ": is also the --out file ("
                                          << args->out << ")");
            }
            args->reg.finalize();
            args->reg.refuse_fpfh_only();
            // A wrong --voxel makes matching slow (minutes on a raw KITTI scan): say so at once.
            args->reg.opts.on_warning = [](const std::string& w) {
              std::cerr << "cotreg register: warning: " << w << " (registering on)\n";
            };
            const RegisterCli& reg = args->reg;
            if (reg.model)
              std::cout << "model " << reg.model_path << ": matcher " << reg.matcher << ", rotation search "
                        << reg.rotation_search << (reg.rotation_search_from_model ? " (the model file's setting)" : "")
                        << "\n";
            PairEntry e;
            e.source = args->source;
            e.target = args->target;
            if (!args->gt.empty()) {
              e.T = transform_text_read(args->gt);
              e.has_gt = true;
            }
            const PairReport r = cli_register_entry(e, args->reg, nullptr);
            cli_print_report(r, std::cout);
            if (!args->out.empty() && r.ok) transform_text_write(args->out, r.T);
            if (!args->save_corr.empty()) cli_save_correspondences(args->save_corr, r);
            if (args->json) {
              nlohmann::json j = cli_report_json(r);
              if (reg.model) j["rotation_search"] = reg.rotation_search;
              std::cout << j.dump() << "\n";
            }
            if (!r.ok) {
              std::cerr << "cotreg register: no pose (" << r.status << ")\n";
              return kExitNotRegistered;
            }
            return kExitOk;
          }};
}

}  // namespace cotreg

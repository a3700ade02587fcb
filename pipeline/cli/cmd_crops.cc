// cotreg crops SCAN... --out DIR: a fixed, seeded set of generated crop pairs (pair list + PLYs),
// e.g. a held-out tuning set from the training scans (pipeline/train/crop_set.h).
#include <iostream>

#include "pipeline/cli/cli_common.h"
#include "pipeline/train/crop_set.h"

namespace cotreg {

Subcommand cli_add_crops(CLI::App& root) {
  struct Args {
    std::vector<std::string> scans;
    std::string out;
    CropSetOptions opts;
    std::string split = "any";
  };
  auto args = std::make_shared<Args>();
  // Defaults for a 3DMatch-like indoor set: overlap 0.2-0.5, relative rotation up to 60 deg
  // (30 per crop), 2.5 cm resampling as the ds025 fragments.
  args->opts.crop.overlap_min = 0.2;
  args->opts.crop.overlap_max = 0.5;
  args->opts.crop.max_rotation_deg = 30;
  args->opts.crop.voxel = 0.025;
  CLI::App* app = root.add_subcommand(
      "crops", "write a seeded set of crop pairs of real single scans: OUT/pairs.txt (pair list with ground truth), OUT/clouds/*.ply, OUT/crops.json");
  app->add_option("scans", args->scans, "real single scans (.ply, .pcd, .npy, .bin)")->required();
  app->add_option("--out", args->out, "output folder")->required();
  app->add_option("--per-scan", args->opts.per_scan, "pairs per scan")->capture_default_str();
  app->add_option("--seed", args->opts.seed, "seed of the set (its own stream: never a training run's crops)")->capture_default_str();
  app->add_option("--overlap-min", args->opts.crop.overlap_min, "smallest drawn overlap")->capture_default_str();
  app->add_option("--overlap-max", args->opts.crop.overlap_max, "largest drawn overlap")->capture_default_str();
  app->add_option("--max-rotation-deg", args->opts.crop.max_rotation_deg, "random rotation of each crop, up to (deg)")->capture_default_str();
  app->add_option("--max-translation", args->opts.crop.max_translation, "random translation of each crop, up to (m)")->capture_default_str();
  app->add_option("--voxel", args->opts.crop.voxel, "resampling voxel of each crop (m; 0 = none)")->capture_default_str();
  app->add_option("--noise", args->opts.crop.noise_sigma, "Gaussian noise per coordinate (m)")->capture_default_str();
  app->add_option("--overlap-radius", args->opts.crop.overlap_radius, "radius of the measured overlap (m)")->capture_default_str();
  app->add_option("--split", args->split, "slab direction: any | horizontal (LiDAR)")->check(CLI::IsMember({"any", "horizontal"}))->capture_default_str();
  return {app, [args](const std::string&) {
            args->opts.crop.split = args->split == "horizontal" ? CropSplit::kHorizontal : CropSplit::kAnyDirection;
            const CropSetResult r = crop_set_write(args->scans, args->opts, args->out);
            double lo = 1, hi = 0;
            for (const auto& p : r.pairs) {
              lo = std::min(lo, p.overlap_measured);
              hi = std::max(hi, p.overlap_measured);
            }
            std::cout << "wrote " << r.pairs.size() << " pairs to " << r.pair_list << " (measured overlap " << lo << " - " << hi
                      << "; manifest " << r.manifest << ")\n";
            return kExitOk;
          }};
}

}  // namespace cotreg

// cotreg_kpconv_calibrate: neighbour limits per pyramid stage at the 80th percentile, as the
// peers' calibrate_neighbors (see kpconv/pyramid.h). Clouds are read in the order given and
// grouped into batches of --batch clouds (2 = the source/target pairs of training).
//
//   cotreg_kpconv_calibrate [--voxel 0.025] [--conv-radius 2.5] [--stages 4] [--keep 0.8]
//                           [--samples 2000] [--batch 2] CLOUD...
// Each cloud is first voxelised at --voxel (barycentres, as training and inference do): stage 0
// of the pyramid is the input as given, so raw scans would count the neighbours of points the
// network never sees (KITTI at 0.3 m: 623 instead of 72).
// Prints one JSON object: limits, samples per stage, batches used, whether the threshold was met.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "common/check.h"
#include "common/process_init.h"
#include "kpconv/pyramid.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/io/cloud_io.h"

int main(int argc, char** argv) {
  using namespace cotreg;
  ignore_file_size_signal();  // a write past `ulimit -f` fails with a message
                              // (common/process_init.h)
  CLI::App app{"Calibrate KPConv neighbour limits (80th percentile of valid neighbours per stage)"};
  PyramidOptions opt;
  NeighborCalibrationOptions cal;
  int batch_size = 2;
  std::vector<std::string> files;
  app.add_option("--voxel", opt.first_voxel, "first voxel size dl0 in metres (3DMatch 0.025, KITTI 0.3)");
  app.add_option("--conv-radius", opt.conv_radius, "conv radius in voxels (3DMatch 2.5, KITTI 4.25)");
  app.add_option("--stages", opt.num_stages, "pyramid stages");
  app.add_option("--keep", cal.keep_ratio, "kept fraction of neighbourhoods (peers 0.8)");
  app.add_option("--samples", cal.samples_threshold, "stop once every stage has more samples than this");
  app.add_option("--batch", batch_size, "clouds per batch (2 = pairs)")->check(CLI::PositiveNumber);
  app.add_option("clouds", files, "point cloud files (.ply/.pcd/.npy/.bin)")->required();
  CLI11_PARSE(app, argc, argv);
  try {
    opt.neighbor_limits.assign(opt.num_stages, 0);
    size_t next = 0;
    auto next_batch = [&](std::vector<PointsF>& b) {
      if (next >= files.size()) return false;
      b.clear();
      VoxelOptions vo;
      vo.voxel_size = opt.first_voxel;
      vo.mode = VoxelMode::kBarycentre;
      for (int i = 0; i < batch_size && next < files.size(); ++i)
        b.push_back(voxel_subsample(cloud_read(files[next++]), vo).cloud.points);
      return true;
    };
    const NeighborCalibrationResult r = kpconv_calibrate_neighbor_limits(next_batch, opt, cal);
    std::ostringstream js;
    auto list = [&js](const auto& v) {
      js << "[";
      for (size_t i = 0; i < v.size(); ++i) js << (i ? ", " : "") << v[i];
      js << "]";
    };
    js << "{\"limits\": ";
    list(r.limits);
    js << ", \"samples\": ";
    list(r.samples);
    js << ", \"batches_used\": " << r.batches_used << ", \"threshold_reached\": "
       << (r.threshold_reached ? "true" : "false") << ", \"voxel\": " << opt.first_voxel
       << ", \"conv_radius\": " << opt.conv_radius << ", \"keep_ratio\": " << cal.keep_ratio << "}";
    std::cout << js.str() << std::endl;
    if (!r.threshold_reached)
      std::cerr << "warning: ran out of clouds before every stage had " << cal.samples_threshold
                << " samples; limits are from fewer samples\n";
  } catch (const std::exception& e) {
    std::cerr << "cotreg_kpconv_calibrate: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

// Whole-backbone forward + backward on the real 3DMatch pair (cloud_bin_0 + cloud_bin_6, 2.5 cm,
// 18977 + 15953 points), one configuration per process so the peak RSS is that configuration's.
//   kpconv_backbone_bench --config paper|half [--threads 2] [--repeats 3] [--data DIR]
// paper: CoFiNet widths at 2.5 cm; half: first_feats 64, bottleneck 128, 5 cm (the 2.5 cm clouds
// barycentre-subsampled at 5 cm as stage 0). Loss = sum(point_feats .* G). Prints one JSON line.
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <iostream>
#include <sstream>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "autograd/gemm.h"
#include "autograd/ops/elementwise.h"
#include "autograd/ops/reduce.h"
#include "kpconv/backbone.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/io/cloud_io.h"

namespace {
double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  using namespace cotreg;
  CLI::App app{"KPConv backbone forward+backward on the real 3DMatch pair"};
  std::string config = "half", data = COTREG_DATA_DIR;
  int threads = 2, repeats = 3;
  app.add_option("--config", config, "paper | half")->check(CLI::IsMember({"paper", "half"}));
  app.add_option("--threads", threads)->check(CLI::PositiveNumber);
  app.add_option("--repeats", repeats)->check(CLI::PositiveNumber);
  app.add_option("--data", data, "the shared data folder");
  CLI11_PARSE(app, argc, argv);
  try {
#ifdef COTREG_HAVE_OPENMP
    omp_set_num_threads(threads);
#endif
    ag::gemm_set_num_threads(threads);
    const std::string dir = data + "/3dmatch/fragments/7-scenes-redkitchen/";
    std::vector<PointsF> clouds = {cloud_read(dir + "cloud_bin_6.ds025.ply").points,
                                   cloud_read(dir + "cloud_bin_0.ds025.ply").points};
    BackboneConfig cfg = config == "paper" ? BackboneConfig::cofinet_3dmatch() : BackboneConfig::cpu_half_5cm();
    if (cfg.pyramid.first_voxel > 0.025) {
      VoxelOptions vo;
      vo.voxel_size = cfg.pyramid.first_voxel;
      for (auto& c : clouds) {
        PointCloud pc;
        pc.points = c;
        c = voxel_subsample(pc, vo).cloud.points;
      }
    }
    const double t0 = now_ms();
    const Pyramid pyr = kpconv_pyramid_build(clouds, cfg.pyramid);
    const double t_pyr = now_ms() - t0;
    const Backbone model = backbone_make(cfg);
    const ag::Tensor ones = ag::Tensor::full({pyr.stages[0].points.dim(0), 1}, 1.f);
    std::vector<double> fwd, bwd;
    for (int r = 0; r < repeats + 1; ++r) {  // first run = warm-up
      for (auto& [n, t] : backbone_parameters(model)) t.zero_grad();
      ag::Tape tape;
      const double a = now_ms();
      BackboneOutput out = backbone_forward(tape, model, pyr, ones);
      ag::Tensor G = ag::Tensor::randn(out.point_feats.shape, 7);
      ag::Tensor loss = ag::sum_all(tape, ag::mul(tape, out.point_feats, G));
      const double b = now_ms();
      ag::backward(tape, loss);
      const double c = now_ms();
      if (r > 0) fwd.push_back(b - a), bwd.push_back(c - b);
    }
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    std::ostringstream js;
    js << "{\"config\": \"" << config << "\", \"threads\": " << threads << ", \"points_per_stage\": [";
    for (size_t s = 0; s < pyr.stages.size(); ++s) js << (s ? ", " : "") << pyr.stages[s].points.dim(0);
    js << "], \"neighbour_cols\": [";
    for (size_t s = 0; s < pyr.stages.size(); ++s) js << (s ? ", " : "") << pyr.stages[s].neighbors.cols();
    js << "], \"parameters\": " << backbone_parameter_count(model) << ", \"pyramid_ms\": " << t_pyr
       << ", \"fwd_ms\": " << median(fwd) << ", \"bwd_ms\": " << median(bwd)
       << ", \"fwdbwd_ms\": " << median(fwd) + median(bwd) << ", \"repeats\": " << repeats
       << ", \"peak_rss_mb\": " << ru.ru_maxrss / 1024.0 << "}";
    std::cout << js.str() << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "kpconv_backbone_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

// LGR diagnostics (docs/benchmarks.md, "LGR"): for each pair of a 3DMatch-style pair list, how
// many of the model's COT correspondences and patch groups are inliers under the ground truth,
// and what each LGR mode (fit / triplets at 5 and 10 cm) finds. A diagnostic, not a benchmark:
//   build/lgr_diag [DATASET_DIR [MODEL]]   (defaults: <data>/3dmatch, models/cotreg-cpu-small-v1t.bin)
// Built by `make bench`. Reads ground truth (it scores), so it is not an inference path.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <map>
#include <string>
#include <vector>

#include "autograd/tape.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/datasets.h"
#include "pipeline/model/model_io.h"
#include "pipeline/model/register_learned.h"

namespace cotreg {
namespace {

void run(const std::string& pairs_dir, const std::string& model_path) {
  const CotregModel model = cotreg_model_load(model_path);
  const Dataset ds = dataset_open(pairs_dir);
  for (size_t p = 0; p < ds.pairs.size(); ++p) {
    const PairEntry& e = ds.pairs[p];
    if (!e.has_gt) continue;
    const PointCloud s = register_learned_voxelise(model, cloud_read(e.source));
    const PointCloud t = register_learned_voxelise(model, cloud_read(e.target));
    ag::Tape tape;
    const CotregMatches m = cotreg_match(model, cotreg_forward(tape, model, s.points, t.points), {});
    const Eigen::Matrix3d R = e.T.topLeftCorner<3, 3>();
    const Eigen::Vector3d tr = e.T.topRightCorner<3, 1>();
    const Eigen::Index K = m.src.rows();
    std::vector<double> residual(K);
    for (Eigen::Index k = 0; k < K; ++k)
      residual[k] = (R * m.src.row(k).cast<double>().transpose() + tr - m.tgt.row(k).cast<double>().transpose()).norm();
    auto gt_inliers = [&](double r) { return std::count_if(residual.begin(), residual.end(), [r](double d) { return d < r; }); };
    std::map<int32_t, std::pair<int, int>> groups;  // patch pair -> (correspondences, inliers within 10 cm)
    for (Eigen::Index k = 0; k < K; ++k) {
      auto& g = groups[m.patch[k]];
      ++g.first;
      g.second += residual[k] < 0.1;
    }
    int with3 = 0, majority = 0;
    for (const auto& [id, g] : groups) {
      with3 += g.second >= 3;
      majority += 2 * g.second > g.first;
    }
    std::printf("pair %zu (%s): %ld correspondences, GT inliers %ld within 5 cm / %ld within 10 cm; %zu patch groups, "
                "%d with >= 3 inliers, %d with a majority\n",
                p, e.benchmark.c_str(), static_cast<long>(K), static_cast<long>(gt_inliers(0.05)),
                static_cast<long>(gt_inliers(0.1)), groups.size(), with3, majority);
    Eigen::VectorXd w(K);
    for (Eigen::Index k = 0; k < K; ++k) w[k] = m.score[k];
    for (LgrLocal local : {LgrLocal::kFit, LgrLocal::kTriplets})
      for (double r : {0.05, 0.1}) {
        LgrOptions o;
        o.local = local;
        o.acceptance_radius = r;
        const LgrResult L = lgr_register(m.src, m.tgt, w, m.patch, o);
        std::printf("  %-8s r %.2f: %5d hypotheses, best group %3d, inliers %4d (GT pose %4ld), RRE %6.1f deg, RTE %.2f m\n",
                    lgr_local_name(local), r, L.hypotheses, L.best_group, L.inliers, static_cast<long>(gt_inliers(r)),
                    rotation_error_deg(L.T.topLeftCorner<3, 3>(), R), translation_error(L.T.topRightCorner<3, 1>(), tr));
      }
  }
}

}  // namespace
}  // namespace cotreg

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : std::string(COTREG_DATA_DIR) + "/3dmatch";
  const std::string model = argc > 2 ? argv[2] : std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin";
  try {
    cotreg::run(dir, model);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lgr_diag: %s\n", e.what());
    return 1;
  }
  return 0;
}

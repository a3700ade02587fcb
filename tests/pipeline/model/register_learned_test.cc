#include "pipeline/model/register_learned.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <string>

#include "pipeline/io/cloud_io.h"
#include "pipeline/io/datasets.h"
#include "autograd/tape.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/model/model_io.h"

namespace cotreg {
namespace {

// LGR on the shipped model's matches of 3DMatch pair 6 -> 0 (18 deg apart): it registers the
// pair, and it is lgr_register on the top-n correspondences grouped by their patch pairs. The
// triplet mode at 5 cm: v1t's patches are mostly outliers, and the peer's one fit per patch at
// 10 cm ends 0.34 m off on this pair (docs/benchmarks.md, "LGR").
TEST(RegisterLearned, LgrRegistersARealPairFromThePatchGroups) {
  const CotregModel model = cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin");
  const Dataset ds = dataset_open(std::string(COTREG_DATA_DIR) + "/3dmatch");
  const PairEntry& e = ds.pairs.at(0);
  const PointCloud source = cloud_read(e.source), target = cloud_read(e.target);
  LearnedRegisterOptions o;
  o.estimator = Estimator::kLgr;
  o.lgr.local = LgrLocal::kTriplets;
  o.lgr.acceptance_radius = 0.05;
  o.num_samples = 1000;
  const RegisterResult r = register_learned(model, source, target, o);
  ASSERT_TRUE(r.ok) << r.status;
  EXPECT_EQ(r.lgr.status, LgrStatus::kOk);
  EXPECT_GT(r.lgr.hypotheses, 1);
  EXPECT_LT(rotation_error_deg(r.T.topLeftCorner<3, 3>(), e.T.topLeftCorner<3, 3>()), 10.0);
  EXPECT_LT(translation_error(r.T.topRightCorner<3, 1>(), e.T.topRightCorner<3, 1>()), 0.3);

  // The same from the matches directly.
  const PointCloud s = register_learned_voxelise(model, source), t = register_learned_voxelise(model, target);
  ag::Tape tape;
  const CotregMatches m = cotreg_match(model, cotreg_forward(tape, model, s.points, t.points), o.match);
  ASSERT_EQ(m.patch.size(), m.score.size());
  const Eigen::Index n = std::min<Eigen::Index>(1000, m.src.rows());
  Eigen::VectorXd w(n);
  for (Eigen::Index k = 0; k < n; ++k) w[k] = m.score[k];
  const LgrResult direct = lgr_register(m.src.topRows(n), m.tgt.topRows(n), w,
                                        std::vector<int32_t>(m.patch.begin(), m.patch.begin() + n), o.lgr);
  EXPECT_EQ(direct.best_group, r.lgr.best_group);
  EXPECT_EQ(direct.T, r.T);
}

TEST(RegisterLearned, LgrWithoutPatchGroupsIsNotOk) {
  PointsF s(4, 3), t(4, 3);
  s << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  t = s;
  RegisterResult r;
  register_estimate(s, t, Eigen::VectorXd::Ones(4), {}, Estimator::kLgr, {}, &r);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.status, "lgr: no patch groups");
  register_estimate(s, t, Eigen::VectorXd::Ones(4), {0, 0, 0, 0}, Estimator::kLgr, {}, &r);
  EXPECT_TRUE(r.ok) << r.status;
  EXPECT_LT((r.T - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-6);
}

// Diagnostics, not a check (disabled; docs/benchmarks.md, "LGR"): per validation pair, how many
// of v1t's COT correspondences and patch groups are inliers under the ground truth, and what
// each LGR mode finds. Run: build/model_tests --gtest_also_run_disabled_tests
//   --gtest_filter='RegisterLearned.DISABLED_LgrDiagnostics'
TEST(RegisterLearned, DISABLED_LgrDiagnostics) {
  const CotregModel model = cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin");
  const Dataset ds = dataset_open(std::string(COTREG_DATA_DIR) + "/3dmatch");
  for (size_t p = 0; p < ds.pairs.size(); ++p) {
    const PairEntry& e = ds.pairs[p];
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

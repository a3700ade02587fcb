#include "pipeline/model/register_learned.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace cotreg

#include "pipeline/model/register_learned.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <limits>
#include <string>

#include "autograd/tape.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/datasets.h"
#include "pipeline/metrics/metrics.h"
#include "pipeline/model/model_io.h"
#include "pipeline/registration/icp.h"
#include "tests/error_message.h"
#include "tests/omp_threads.h"

namespace cotreg {
namespace {

// The shipped v1t and 3DMatch pair 6 -> 0 (the first validation pair), read once.
struct ShippedPair {
  CotregModel model;
  PairEntry e;
  PointCloud source, target;
};
const ShippedPair& shipped_model_on_pair_6_0() {
  static const ShippedPair p = [] {
    ShippedPair q{cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin"),
                  dataset_open(std::string(COTREG_DATA_DIR) + "/3dmatch").pairs.at(0), {}, {}};
    q.source = cloud_read(q.e.source);
    q.target = cloud_read(q.e.target);
    return q;
  }();
  return p;
}

// LGR on the shipped model's matches of 3DMatch pair 6 -> 0 (18 deg apart): it registers the
// pair, and it is lgr_register on the top-n correspondences grouped by their patch pairs. The
// triplet mode at 5 cm: v1t's patches are mostly outliers, and the peer's one fit per patch at
// 10 cm ends 0.34 m off on this pair (docs/benchmarks.md, "LGR").
TEST(RegisterLearned, LgrRegistersARealPairFromThePatchGroups) {
  const auto& [model, e, source, target] = shipped_model_on_pair_6_0();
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
  // The result's correspondences are those n, best first, their distance 1 - confidence.
  ASSERT_EQ(r.matches.corr.size(), static_cast<size_t>(n));
  for (Eigen::Index k = 0; k < n; k += 97) {
    EXPECT_EQ(r.matches.corr.src[k], m.src_index[k]);
    EXPECT_EQ(r.matches.corr.tgt[k], m.tgt_index[k]);
    EXPECT_FLOAT_EQ(r.matches.corr.feature_dist[k], 1.0f - m.score[k]);
  }
}

// --refine icp on the learned path: the classical path's ICP on the input clouds at 2.5 cm, from
// the RANSAC pose. On 6 -> 0 it takes v1t's 3.4 deg / 2.0 cm to 0.8 deg / 7.9 cm, as it takes
// FPFH's 1.4 deg / 1.9 cm to 0.8 deg / 3.0 cm (the translation slides along the walls).
TEST(RegisterLearned, IcpRefinesTheEstimateOnTheInputClouds) {
  const auto& [model, e, source, target] = shipped_model_on_pair_6_0();
  LearnedRegisterOptions o;
  const RegisterResult plain = register_learned(model, source, target, o);
  o.refine_icp = true;
  const RegisterResult r = register_learned(model, source, target, o);
  ASSERT_TRUE(plain.ok && r.ok) << plain.status << " / " << r.status;
  EXPECT_EQ(plain.ransac.T, r.ransac.T);  // the same estimate before the refinement
  ASSERT_NE(r.icp.status, IcpStatus::kNoCorrespondences);
  EXPECT_EQ(r.T, r.icp.T);
  EXPECT_GT(r.icp.correspondences, 500);  // within 1 cm on the 2.5 cm input clouds
  EXPECT_GT(r.t_icp, 0.0);
  const auto rre = [&](const RegisterResult& x) { return rotation_error_deg(x.T.topLeftCorner<3, 3>(), e.T.topLeftCorner<3, 3>()); };
  const auto rte = [&](const RegisterResult& x) { return translation_error(x.T.topRightCorner<3, 1>(), e.T.topRightCorner<3, 1>()); };
  ASSERT_LT(rre(plain), 10.0);
  EXPECT_LT(rre(r), rre(plain));
  EXPECT_LT(rre(r), 1.5);
  EXPECT_LT(rte(r), 0.1);
  EXPECT_EQ(plain.icp.correspondences, 0);  // off by default: no ICP ran
}

// The shipped wide model (models/cotreg-cpu-wide-v2ts.bin) with the rotation search its file
// stores (plane: what register / eval / demo run with it by default) on 3DMatch pair 21 -> 6, the
// harder 3DMatch validation pair (these weights in one pass miss it at 3 of 5 RANSAC seeds, with
// the search at none; docs/models/README.md): the official rule (e^2 < 0.04 with gt.info)
// registers it, at 10.2 deg / 0.21 m (e^2 0.024). In one pass RANSAC seed 0 ends at 6.2 deg /
// 0.30 m, e^2 0.049, just outside (not asserted: that is the model's weakness, not a behaviour to
// keep). The RRE / RTE bounds are the usual 3DMatch success thresholds (15 deg, 30 cm) beside the
// official rule. 73 forward passes: about 25 s on one core.
TEST(RegisterLearned, ShippedWideModelWithItsStoredSearchRegistersTheHardValidationPair) {
  const CotregModel model = cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-wide-v2ts.bin");
  ASSERT_EQ(model.config.rotation_search, "plane");
  const Dataset ds = dataset_open(std::string(COTREG_DATA_DIR) + "/3dmatch");
  const PairEntry& e = ds.pairs.at(2);
  ASSERT_EQ(e.source_id, 21);
  ASSERT_EQ(e.target_id, 6);
  const PointCloud source = cloud_read(e.source), target = cloud_read(e.target);
  LearnedRegisterOptions o;
  o.rotation_search.group = rotation_group_parse(model.config.rotation_search);
  const RegisterResult r = register_learned(model, source, target, o);
  ASSERT_TRUE(r.ok) << r.status;
  const auto info = ds.info.find({e.scene, e.target_id, e.source_id});
  ASSERT_NE(info, ds.info.end());
  const PairMetrics m = metrics_evaluate_pair(source.points, r.T, e.T, PointsF(0, 3), PointsF(0, 3), &info->second);
  EXPECT_TRUE(m.success_rr) << "e^2 " << m.error2 << ", RRE " << m.rre_deg << " deg, RTE " << m.rte_m << " m";
  EXPECT_LT(m.rre_deg, 15.0);
  EXPECT_LT(m.rte_m, 0.3);
}

// The weighted-SVD estimator (the paper's alternative to RANSAC) weighs each correspondence by
// its confidence: 12 true matches and 4 gross outliers with confidence 0 give the pose exactly;
// the same with equal weights does not.
TEST(RegisterLearned, SvdEstimatorWeighsTheCorrespondencesByConfidence) {
  const Eigen::Matrix4d T = transform_from_rt(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(),
                                              {0.2, -0.1, 0.3});
  PointsF s(16, 3);
  for (int k = 0; k < 16; ++k) s.row(k) << 0.1f * k, std::sin(0.7f * k), std::cos(1.3f * k);
  PointsF t = transform_points(T, s);
  Eigen::VectorXd w = Eigen::VectorXd::Constant(16, 0.8);
  for (int k = 12; k < 16; ++k) {
    t.row(k) += Eigen::RowVector3f(1.5f, -2.0f, 0.5f * k);
    w[k] = 0;
  }
  RegisterResult r;
  register_estimate(s, t, w, {}, Estimator::kSvd, {}, &r);
  ASSERT_TRUE(r.ok) << r.status;
  EXPECT_LT((r.T - T).cwiseAbs().maxCoeff(), 1e-5);
  register_estimate(s, t, Eigen::VectorXd::Ones(16), {}, Estimator::kSvd, {}, &r);
  ASSERT_TRUE(r.ok) << r.status;
  EXPECT_GT((r.T - T).cwiseAbs().maxCoeff(), 0.05);
}

// An empty or near-empty cloud is refused up front, naming the side (as register_pair does),
// not deep in the pyramid.
TEST(RegisterLearned, CloudsOfFewerThanThreePointsAreRefusedNamingTheSide) {
  const auto& p = shipped_model_on_pair_6_0();
  PointCloud two;
  two.points = p.source.points.topRows(2);
  for (const bool src_side : {true, false}) {
    const std::string msg = test::error_message([&] {
      register_learned(p.model, src_side ? two : p.source, src_side ? p.target : PointCloud{},
                       LearnedRegisterOptions{});
    });
    EXPECT_NE(msg.find(src_side ? "the source cloud has 2 points (need >= 3)"
                                : "the target cloud has 0 points (need >= 3)"),
              std::string::npos)
        << msg;
  }
}

// Enough input points, but one voxel of the model's grid after voxelising (a scan of many
// copies of one point): no pose, status too_few_points, on either side and with the search (the
// network would see one point, whose instance-normed descriptor is zero and cannot be
// normalised for the fine OT: that aborted the process before, with 1 thread or 2).
TEST(RegisterLearned, ACloudInsideOneVoxelGivesNoPoseWithoutRunningTheNetwork) {
  const auto& p = shipped_model_on_pair_6_0();
  PointCloud lump;
  lump.points = p.source.points.topRows(100);
  for (Eigen::Index r = 1; r < lump.points.rows(); ++r) lump.points.row(r) = lump.points.row(0);
  const test::OmpThreads threads(2);
  for (const bool src_side : {true, false}) {
    LearnedRegisterOptions o;
    o.rotation_search.group = src_side ? RotationGroup::kNone : RotationGroup::kPlane;
    double t_model = -1;
    int hypothesis = 7;
    const RegisterResult r = register_learned(p.model, src_side ? lump : p.source, src_side ? p.target : lump, o,
                                              &t_model, &hypothesis);
    EXPECT_FALSE(r.ok);
    EXPECT_EQ(r.status, "too_few_points");
    EXPECT_EQ((src_side ? r.src : r.tgt).down.size(), 1);
    EXPECT_GT((src_side ? r.tgt : r.src).down.size(), 1000);
    EXPECT_TRUE(r.matches.corr.src.empty());
    EXPECT_EQ(t_model, 0);
    EXPECT_EQ(hypothesis, -1);
  }
}

// Weights that went non-finite (a diverged run held in memory; model files with NaN are refused
// on load) stop the registration with an error naming the features, not a pose from NaN costs.
TEST(RegisterLearned, NonFiniteWeightsAreAnErrorNamingTheFeatures) {
  const auto& p = shipped_model_on_pair_6_0();
  CotregModel broken =
      cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin");
  const nn::NamedParams params = cotreg_model_parameters(broken);
  ag::TensorT<float> w = params.tensors.front();
  std::fill(w.data(), w.data() + w.numel(), std::numeric_limits<float>::quiet_NaN());
  LearnedRegisterOptions o;
  o.rotation_search.group = RotationGroup::kNone;
  const std::string msg =
      test::error_message([&] { register_learned(broken, p.source, p.target, o); });
  EXPECT_NE(msg.find("features have NaN or Inf entries"), std::string::npos) << msg;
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

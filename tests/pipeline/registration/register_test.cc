#include "pipeline/registration/register.h"

#include <gtest/gtest.h>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/pairs.h"
#include "pipeline/io/ply.h"
#include "pipeline/io/threedmatch.h"
#include "pipeline/metrics/metrics.h"
#include "pipeline/registration/kabsch.h"
#include "pipeline/registration/matching.h"
#include "tests/error_message.h"
#include "tests/omp_threads.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

// The real 3DMatch pair cloud_bin_6 → cloud_bin_0 (7-scenes-redkitchen), with the peer's settings.
TEST(RegisterPair, RegistersReal3DMatchPairAndIsThreadIndependent) {
  const auto pairs = pairs_convert_dataset(test::data_dir() + "/3dmatch");
  const PairEntry& e = pairs[0];
  ASSERT_EQ(e.source_id, 6);
  const PointCloud src = ply_read(e.source), tgt = ply_read(e.target);
  RegisterOptions o;
  o.refine_icp = true;
  const RegisterResult a = [&] { test::OmpThreads one(1); return register_pair(src, tgt, o); }();
  const RegisterResult b = [&] { test::OmpThreads two(2); return register_pair(src, tgt, o); }();
  ASSERT_TRUE(a.ok) << a.status;
  EXPECT_TRUE(a.warnings.empty()) << a.warnings.front();  // 52 of 9630 normals degenerate
  EXPECT_EQ(a.T, b.T);
  EXPECT_EQ(a.ransac.iterations, b.ransac.iterations);
  EXPECT_GT(a.matches.corr.size(), 500u);
  EXPECT_LT(metrics_rre_deg(a.T, e.T), 5.0);
  EXPECT_LT(metrics_rte(a.T, e.T), 0.15);
  EXPECT_LT(metrics_rmse(src.points, a.T, e.T), 0.2);
  const auto info = gt_info_read(test::data_dir() + "/3dmatch/gt_subset/7-scenes-redkitchen/gt.info");
  EXPECT_LT(metrics_3dmatch_error2(a.T, e.T, info[0].info), k3DMatchRecallThreshold2);
}

// --estimator svd on the FPFH path: one Kabsch fit on every match, no RANSAC. The target is the
// source moved by two voxels along x, so the voxel grid and the features move with it and the
// matches are (nearly all) exact: the fit recovers the shift.
TEST(RegisterPair, SvdEstimatorFitsEveryFpfhMatchWithoutRansac) {
  const PointCloud src = ply_read(test::data_dir() + "/3dmatch/fragments/7-scenes-redkitchen/cloud_bin_0.ds025.ply");
  Eigen::Matrix4d shift = Eigen::Matrix4d::Identity();
  shift(0, 3) = 0.1;
  const PointCloud tgt = transform_cloud(shift, src);
  RegisterOptions o;
  o.voxel = 0.05;
  o.estimator = Estimator::kSvd;
  const RegisterResult r = register_pair(src, tgt, o);
  ASSERT_TRUE(r.ok) << r.status;
  EXPECT_EQ(r.status, "ok");
  EXPECT_EQ(r.ransac.iterations, 0);  // RANSAC did not run
  EXPECT_EQ(r.T, r.svd.T);
  EXPECT_LT(metrics_rre_deg(r.T, shift), 0.5);
  EXPECT_LT(metrics_rte(r.T, shift), 0.01);
  // Exactly the unweighted Kabsch fit of the matched points.
  PointsF cs, ct;
  correspondences_points(r.src.down.points, r.tgt.down.points, r.matches.corr, &cs, &ct);
  ASSERT_GT(cs.rows(), 100);
  EXPECT_EQ(r.T, kabsch_solve(cs, ct).T);
}

TEST(Estimator, NamesRoundTripAndUnknownNamesAreRefused) {
  for (Estimator e : {Estimator::kRansac, Estimator::kSvd}) {
    Estimator back = e == Estimator::kRansac ? Estimator::kSvd : Estimator::kRansac;
    ASSERT_TRUE(estimator_parse(estimator_name(e), &back));
    EXPECT_EQ(back, e);
  }
  EXPECT_STREQ(estimator_name(Estimator::kSvd), "svd");
  Estimator e = Estimator::kSvd;
  EXPECT_FALSE(estimator_parse("RANSAC", &e));
  EXPECT_FALSE(estimator_parse("", &e));
  EXPECT_EQ(e, Estimator::kSvd);  // untouched on failure
}

TEST(RegisterPair, RansacAndIcpDistancesAreTheFactorsTimesTheVoxel) {
  RegisterOptions o;
  o.voxel = 0.05;
  o.ransac_distance_factor = 2.0;
  o.icp_distance_factor = 0.5;
  o.ransac.max_correspondence_distance = 7;  // overwritten
  o.ransac.score = RansacScore::kOpen3dFitness;
  o.ransac_score = RansacScore::kCorrespondenceInliers;
  o.ransac.max_iterations = 123;  // kept
  const RansacOptions r = ransac_options_of(o);
  EXPECT_DOUBLE_EQ(r.max_correspondence_distance, 0.1);
  EXPECT_EQ(r.score, RansacScore::kCorrespondenceInliers);
  EXPECT_EQ(r.max_iterations, 123);
  EXPECT_DOUBLE_EQ(icp_options_of(o).max_correspondence_distance, 0.025);
  EXPECT_EQ(ransac_options_of(RegisterOptions{}).score, RansacScore::kOpen3dFitness);  // Open3D's by default
}

// A cloud in millimetres under the default 2.5 cm voxel: every point is its own voxel with no
// neighbour within the normal radius, so FPFH is degenerate; the result says so, naming the cloud.
TEST(RegisterPair, AVoxelThatDoesNotFitTheCloudIsAWarningNamingIt) {
  const std::string dir = test::data_dir() + "/3dmatch/fragments/7-scenes-redkitchen/";
  PointCloud mm = ply_read(dir + "cloud_bin_6.ds025.ply");
  mm.points *= 1000.f;
  const PointCloud tgt = ply_read(dir + "cloud_bin_0.ds025.ply");
  RegisterOptions o;
  o.ransac.max_iterations = 1000;
  std::vector<std::string> early;
  o.on_warning = [&](const std::string& w) { early.push_back(w); };
  const RegisterResult r = register_pair(mm, tgt, o);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_EQ(early, r.warnings);  // the same text, told before matching
  const std::string& w = r.warnings[0];
  EXPECT_NE(w.find("the source cloud: " + std::to_string(r.src.down.size()) + " of " +
                   std::to_string(r.src.down.size()) + " points (100 %)"),
            std::string::npos)
      << w;
  EXPECT_NE(w.find("normal radius 0.05 (2 x voxel 0.025)"), std::string::npos) << w;
  EXPECT_LT(r.tgt.num_degenerate_normals, r.tgt.down.size() / 100);
  // The threshold: a quarter of the points.
  PreparedCloud c;
  c.down.points.resize(100, 3);
  c.num_degenerate_normals = 24;
  EXPECT_EQ(register_degenerate_warning(c, o, "target"), "");
  c.num_degenerate_normals = 25;
  EXPECT_EQ(register_degenerate_warning(c, o, "target")
                .rfind("the target cloud: 25 of 100 points (25 %)", 0),
            0u);
}

TEST(RegisterPair, RejectsTinyClouds) {
  PointCloud two;
  two.points = test::random_points(2, 1);
  EXPECT_THROW(register_pair(two, two, RegisterOptions{}), Error);
}

TEST(RegisterPair, AnErrorInOneCloudsPreparationNamesThatCloud) {
  PointCloud ok, far;
  ok.points = test::random_points(50, 3);
  far.points = ok.points;
  far.points(7, 0) = 3e35f;  // beyond the voxel grid at 2.5 cm
  for (const bool source_bad : {true, false}) {
    const std::string msg = test::error_message(
        [&] { register_pair(source_bad ? far : ok, source_bad ? ok : far, RegisterOptions{}); });
    EXPECT_EQ(msg.rfind(source_bad ? "the source cloud: voxel_subsample"
                                   : "the target cloud: voxel_subsample",
                        0),
              0u)
        << msg;
  }
}

}  // namespace
}  // namespace cotreg

#include "experiments/lidar/lidar_table.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

namespace cotreg {
namespace {

LidarPair pair_with(double yaw_deg, const Eigen::Vector3d& t) {
  LidarPair p;
  p.key = "p";
  p.set = kLidarSetOfficial;
  p.T.block<3, 3>(0, 0) =
      Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  p.T.block<3, 1>(0, 3) = t;
  return p;
}

// Table 3: success iff RRE < 5 deg and RTE < 2 m, both strict.
TEST(LidarTable, SuccessNeedsBothErrorsStrictlyBelowTheirThresholds) {
  EXPECT_TRUE(lidar_success(4.99, 1.99));
  EXPECT_FALSE(lidar_success(5.0, 0.1));
  EXPECT_FALSE(lidar_success(0.1, 2.0));
  EXPECT_FALSE(lidar_success(0.1, 10.0));  // a KITTI benchmark pair is >= 10 m apart
}

// The identity row's item is the ground truth's own rotation and translation, judged by both.
TEST(LidarTable, IdentityItemIsTheGroundTruthsOwnMotion) {
  const nlohmann::json near = lidar_identity_item(pair_with(3.0, {1.2, 0.0, 0.5}));
  EXPECT_NEAR(near["rre_deg"].get<double>(), 3.0, 1e-9);
  EXPECT_NEAR(near["rte_m"].get<double>(), std::hypot(1.2, 0.5), 1e-12);
  EXPECT_TRUE(near["success"].get<bool>());
  EXPECT_EQ(near["set"], kLidarSetOfficial);
  EXPECT_EQ(near["method"], "identity (no registration)");
  EXPECT_FALSE(
      lidar_identity_item(pair_with(1.0, {10.0, 0.0, 0.0}))["success"].get<bool>());  // 10 m apart
  EXPECT_FALSE(
      lidar_identity_item(pair_with(6.0, {0.1, 0.0, 0.0}))["success"].get<bool>());  // turned 6 deg
}

// The paper's columns: RTE in cm, RRE in degrees, RR in percent; no estimator for the identity.
TEST(LidarTable, RowsGiveTheRteInCentimetresAndTheIdentityNoEstimator) {
  RecallRow fpfh;
  fpfh.group = "official";
  fpfh.method = "FPFH + RANSAC (ours)";
  fpfh.pairs = 4;
  fpfh.successes = 3;
  fpfh.rr_percent = 75;
  fpfh.mean_rre_deg = 1.234;
  fpfh.mean_rte_m = 0.0567;
  RecallRow id = fpfh;
  id.method = "identity (no registration)";
  const auto rows = lidar_table_rows({fpfh, id});
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"FPFH + RANSAC (ours)", "RANSAC-50k", "5.7", "1.23",
                                               "75.0", "4", "official"}));
  EXPECT_EQ(rows[1][1], "-");
}

}  // namespace
}  // namespace cotreg

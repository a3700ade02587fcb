#include "pipeline/registration/fpfh.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>

#include "common/check.h"
#include "pipeline/io/npy.h"

namespace cotreg {
namespace {

const std::string kFix = std::string(COTREG_SOURCE_DIR) + "/tests/fixtures/pipeline/";

// Fixture: tests/fixtures/gen_fpfh_open3d.py (Open3D 0.16.1 compute_fpfh_feature, radius 0.25,
// max_nn 40, on float32 points and normals). Histogram entries range over [0, 200]; we compute
// in double from the same float inputs, so the only differences are rounding: tolerance 1e-4.
TEST(Fpfh, MatchesOpen3DComputeFpfhFeature) {
  const PointCloud pts = npy_read_cloud(kFix + "fpfh_points.npy");
  const PointCloud nrm = npy_read_cloud(kFix + "fpfh_normals.npy");
  const NpyArray ref = npy_read(kFix + "fpfh_features.npy");
  ASSERT_EQ(ref.shape, (std::vector<int64_t>{pts.size(), 33}));
  const FpfhResult f = fpfh_compute(pts.points, nrm.points, {0.25, 40});
  EXPECT_EQ(f.num_empty, 1);  // the isolated point
  double max_err = 0;
  for (Eigen::Index i = 0; i < pts.size(); ++i)
    for (int c = 0; c < 33; ++c) max_err = std::max(max_err, std::fabs(f.features(i, c) - ref.values[i * 33 + c]));
  EXPECT_LT(max_err, 1e-4);
  EXPECT_GT(ref.values[0 * 33 + 5] + ref.values[0 * 33 + 16], 0.0);  // the fixture is not all zeros
}

TEST(Fpfh, BlocksSumTo200AndInvariantToRigidMotion) {
  const PointCloud pts = npy_read_cloud(kFix + "fpfh_points.npy");
  const PointCloud nrm = npy_read_cloud(kFix + "fpfh_normals.npy");
  const FpfhResult f = fpfh_compute(pts.points, nrm.points, {0.25, 40});
  for (int b = 0; b < 3; ++b) EXPECT_NEAR(f.features.row(0).segment(11 * b, 11).sum(), 200.0, 1e-3);
  const Eigen::Matrix3f R = Eigen::AngleAxisf(0.7f, Eigen::Vector3f(1, 2, 3).normalized()).toRotationMatrix();
  const PointsF p2 = (pts.points * R.transpose()).rowwise() + Eigen::RowVector3f(0.3f, -0.2f, 0.1f);
  const PointsF n2 = nrm.points * R.transpose();
  const FpfhResult g = fpfh_compute(p2, n2, {0.25, 40});
  // Rotation changes float rounding, which can move a neighbour across the radius: compare medians.
  std::vector<float> err;
  for (Eigen::Index i = 0; i < f.features.rows(); ++i) err.push_back((f.features.row(i) - g.features.row(i)).cwiseAbs().maxCoeff());
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  EXPECT_LT(err[err.size() / 2], 1e-2);
}

TEST(Fpfh, RejectsMismatchedNormals) {
  const PointsF p = PointsF::Random(10, 3);
  const PointsF n = PointsF::Random(9, 3);
  EXPECT_THROW(fpfh_compute(p, n, {0.1, 10}), Error);
  EXPECT_THROW(fpfh_compute(p, p, {-1.0, 10}), Error);
}

}  // namespace
}  // namespace cotreg

#include "pipeline/registration/fpfh.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>

#include "common/check.h"
#include "common/rng.h"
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

// The fast alpha bin must equal the bin from std::atan2 everywhere, including right at the bin
// edges (where it falls back to atan2) and on the axes and signed zeros.
TEST(Fpfh, AlphaBinEqualsAtan2BinIncludingEdges) {
  const auto ref_bin = [](double y, double x) {
    const int h = static_cast<int>(std::floor(11 * ((std::atan2(y, x) + M_PI) / (2.0 * M_PI))));
    return h < 0 ? 0 : h >= 11 ? 10 : h;
  };
  Rng rng(7);
  double max_err = 0;
  int checked = 0;
  for (int i = 0; i < 200000; ++i) {
    const double y = rng.normal(), x = rng.normal();
    max_err = std::max(max_err, std::fabs(fpfh_atan2_approx(y, x) - std::atan2(y, x)));
    ASSERT_EQ(fpfh_alpha_bin(y, x), ref_bin(y, x)) << y << " " << x;
    ++checked;
  }
  EXPECT_LT(max_err, 1e-8);
  // Directions at every bin edge -pi + 2 pi k / 11, nudged by a few ulps either way.
  for (int k = 0; k <= 11; ++k) {
    const double a = -M_PI + 2.0 * M_PI * k / 11.0;
    for (double d : {-1e-15, -1e-13, 0.0, 1e-13, 1e-15, 1e-7, -1e-7}) {
      for (double scale : {1e-3, 1.0, 7.0}) {
        const double y = scale * std::sin(a + d), x = scale * std::cos(a + d);
        ASSERT_EQ(fpfh_alpha_bin(y, x), ref_bin(y, x)) << "edge " << k << " offset " << d;
        ++checked;
      }
    }
  }
  for (double y : {0.0, -0.0, 1.0, -1.0})
    for (double x : {0.0, -0.0, 1.0, -1.0}) {
      EXPECT_EQ(fpfh_alpha_bin(y, x), ref_bin(y, x)) << y << " " << x;
      EXPECT_NEAR(fpfh_atan2_approx(y, x), std::atan2(y, x), 1e-8) << y << " " << x;
    }
  EXPECT_GT(checked, 200000);
}

TEST(Fpfh, RejectsMismatchedNormals) {
  const PointsF p = PointsF::Random(10, 3);
  const PointsF n = PointsF::Random(9, 3);
  EXPECT_THROW(fpfh_compute(p, n, {0.1, 10}), Error);
  EXPECT_THROW(fpfh_compute(p, p, {-1.0, 10}), Error);
}

}  // namespace
}  // namespace cotreg

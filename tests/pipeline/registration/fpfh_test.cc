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

// Open3D's ComputePairFeatures and ComputeFPFHFeature written out directly (std::atan2, the acos
// comparison, every pair within the radius by brute force): the reference for the hand cloud below.
Eigen::Vector4d naive_pair_features(const Eigen::Vector3d& p1, const Eigen::Vector3d& n1,
                                    const Eigen::Vector3d& p2, const Eigen::Vector3d& n2) {
  Eigen::Vector3d d = p2 - p1;
  const double len = d.norm();
  if (len == 0.0) return Eigen::Vector4d::Zero();
  Eigen::Vector3d a = n1, b = n2;
  const double angle1 = a.dot(d) / len, angle2 = b.dot(d) / len;
  double theta = angle1;
  if (std::acos(std::fabs(angle1)) > std::acos(std::fabs(angle2))) {
    a = n2, b = n1, d = -d, theta = -angle2;
  }
  Eigen::Vector3d v = d.cross(a);
  if (v.norm() == 0.0) return Eigen::Vector4d::Zero();
  v.normalize();
  const Eigen::Vector3d w = a.cross(v);
  return {std::atan2(w.dot(b), a.dot(b)), v.dot(b), theta, len};
}

Eigen::MatrixXd naive_fpfh(const PointsF& pts, const PointsF& nrm, double radius) {
  const Eigen::Index n = pts.rows();
  const auto bin = [](double x) { return std::clamp(static_cast<int>(std::floor(11 * x)), 0, 10); };
  std::vector<std::vector<Eigen::Index>> nb(n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      if (j != i && (pts.row(j) - pts.row(i)).cast<double>().squaredNorm() <= radius * radius)
        nb[i].push_back(j);
  Eigen::MatrixXd spfh = Eigen::MatrixXd::Zero(n, 33), out = Eigen::MatrixXd::Zero(n, 33);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j : nb[i]) {
      const Eigen::Vector4d f =
          naive_pair_features(pts.row(i).cast<double>(), nrm.row(i).cast<double>(),
                              pts.row(j).cast<double>(), nrm.row(j).cast<double>());
      const double incr = 100.0 / static_cast<double>(nb[i].size());
      spfh(i, bin((f(0) + M_PI) / (2 * M_PI))) += incr;
      spfh(i, 11 + bin((f(1) + 1) * 0.5)) += incr;
      spfh(i, 22 + bin((f(2) + 1) * 0.5)) += incr;
    }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (nb[i].empty()) continue;
    Eigen::Matrix<double, 1, 33> acc = Eigen::Matrix<double, 1, 33>::Zero();
    for (Eigen::Index j : nb[i]) {
      const double d2 = (pts.row(j) - pts.row(i)).cast<double>().squaredNorm();
      if (d2 > 0) acc += spfh.row(j) / d2;
    }
    for (int blk = 0; blk < 3; ++blk) {
      const double s = acc.segment(11 * blk, 11).sum();
      out.row(i).segment(11 * blk, 11) = (s == 0 ? 0.0 : 100.0 / s) * acc.segment(11 * blk, 11) +
                                         spfh.row(i).segment(11 * blk, 11);
    }
  }
  return out;
}

// Exact-coordinate edge cases, against the brute-force Open3D formulas: a neighbour's normal equal
// to v (phi = 1, the histogram's last bin), a normal along the line to a neighbour (v = 0: a zero
// feature), a duplicate point among other neighbours (weight 1 / 0 left out), an isolated pair of
// duplicates (only zero features and nothing to weight: FPFH = SPFH) and an isolated point.
TEST(Fpfh, EdgeCasesMatchOpen3DFormulasAndDuplicatesStayFinite) {
  PointsF p(9, 3), n(9, 3);
  const auto put = [&](int i, const Eigen::RowVector3f& pi, const Eigen::RowVector3f& ni) {
    p.row(i) = pi;
    n.row(i) = ni;
  };
  put(0, {0, 0, 0}, {0, 0, 1});
  put(1, {0.25f, 0, 0}, {0, -1, 0});  // = v of the pair (0, 1)
  put(2, {0, 0, 0.25f}, {1, 0, 0});   // point 0's normal lies along the line 0 -> 2
  put(3, {0, 0.25f, 0}, {0, 0, 1});   // a duplicate pair among point 0's neighbours
  put(4, {0, 0.25f, 0}, {0, 1, 0});
  put(5, {5, 5, 5}, {0, 0, 1});  // an isolated duplicate pair
  put(6, {5, 5, 5}, {0, 0, 1});
  put(7, {-5, 0, 0}, {0, 0, 1});                                        // an isolated point
  put(8, {0.25f, 0.25f, 0}, Eigen::RowVector3f(1, 2, 3).normalized());  // a generic normal
  const FpfhResult f = fpfh_compute(p, n, {0.3, 20});
  ASSERT_TRUE(f.features.allFinite());
  EXPECT_EQ(f.num_empty, 1);  // the point at (-5, 0, 0)
  const Eigen::MatrixXd ref = naive_fpfh(p, n, 0.3);
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    for (int c = 0; c < 33; ++c)
      EXPECT_NEAR(f.features(i, c), ref(i, c), 1e-4) << "point " << i << " bin " << c;
  // By hand: the pair (0, 1) has phi = v.n2 = 1, in phi's last bin (21), for both points; the
  // isolated duplicates have one zero feature each (alpha 0, phi 0, theta 0: bins 5, 16, 27).
  EXPECT_GT(f.features(1, 21), 0.f);
  for (int c = 0; c < 33; ++c)
    EXPECT_NEAR(f.features(5, c), c == 5 || c == 16 || c == 27 ? 100.f : 0.f, 1e-4) << c;
}

TEST(Fpfh, RejectsAMaxNnBelowTwoAndNonFiniteNormals) {
  const PointsF p = PointsF::Random(10, 3);
  PointsF n = PointsF::Random(10, 3);
  EXPECT_NO_THROW(fpfh_compute(p, n, {0.5, 2}));
  EXPECT_THROW(fpfh_compute(p, n, {0.5, 1}), Error);
  n(4, 1) = NAN;
  EXPECT_THROW(fpfh_compute(p, n, {0.5, 10}), Error);
}

}  // namespace
}  // namespace cotreg

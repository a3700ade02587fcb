#include "pipeline/registration/fpfh.h"

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "common/check.h"

namespace cotreg {
namespace {

// Open3D's ComputePairFeatures: (alpha = atan2(w.n2, n1.n2), phi = v.n2, theta = n1.d/|d|, |d|),
// with the source/target roles swapped so that the smaller angle to the line is the source.
// alpha is returned as its two arguments, (w.n2, phi, theta, |d|) and alpha_x = n1.n2, and binned
// by fpfh_alpha_bin without calling atan2 (atan2 was a tenth of FPFH's time).
Eigen::Vector4d pair_features(const Eigen::Vector3d& p1, const Eigen::Vector3d& n1, const Eigen::Vector3d& p2,
                              const Eigen::Vector3d& n2, double& alpha_x) {
  alpha_x = 1.0;
  Eigen::Vector4d result;
  Eigen::Vector3d dp2p1 = p2 - p1;
  result(3) = dp2p1.norm();
  if (result(3) == 0.0) return Eigen::Vector4d::Zero();
  Eigen::Vector3d n1c = n1, n2c = n2;
  const double angle1 = n1c.dot(dp2p1) / result(3);
  const double angle2 = n2c.dot(dp2p1) / result(3);
  // Open3D tests acos(|angle1|) > acos(|angle2|); acos is decreasing on [0, 1], so this is
  // |angle1| < |angle2| without two acos calls.
  if (std::fabs(angle1) < std::fabs(angle2)) {
    n1c = n2;
    n2c = n1;
    dp2p1 *= -1.0;
    result(2) = -angle2;
  } else {
    result(2) = angle1;
  }
  Eigen::Vector3d v = dp2p1.cross(n1c);
  const double v_norm = v.norm();
  if (v_norm == 0.0) return Eigen::Vector4d::Zero();
  v /= v_norm;
  const Eigen::Vector3d w = n1c.cross(v);
  result(1) = v.dot(n2c);
  result(0) = w.dot(n2c);   // alpha = atan2(result(0), alpha_x): binned by fpfh_alpha_bin
  alpha_x = n1c.dot(n2c);
  return result;
}

inline int bin11(double x) {  // x in [0, 1] → bin 0..10, clamped
  const int h = static_cast<int>(std::floor(11 * x));
  return h < 0 ? 0 : h >= 11 ? 10 : h;
}

// atan(z) for z in [0, 1]: one reduction by pi/6 to |z'| <= tan(pi/12) = 0.268, then the Taylor
// series to z'^11, whose truncation error is below 0.268^13 / 13 = 3e-9 rad.
inline double atan_unit(double z) {
  constexpr double kInvSqrt3 = 0.57735026918962576451;
  double base = 0.0;
  if (z > 0.26794919243112270) {
    z = (z - kInvSqrt3) / (1.0 + z * kInvSqrt3);
    base = M_PI / 6.0;
  }
  const double z2 = z * z;
  const double p = 1.0 / 11.0;
  const double s = ((((-p * z2 + 1.0 / 9.0) * z2 - 1.0 / 7.0) * z2 + 1.0 / 5.0) * z2 - 1.0 / 3.0) * z2 + 1.0;
  return base + z * s;
}

inline double atan2_approx(double y, double x) {
  const double ax = std::fabs(x), ay = std::fabs(y);
  const double mx = std::max(ax, ay);
  if (mx == 0.0) return std::atan2(y, x);  // signed zeros: atan2's own conventions
  double r = atan_unit(std::min(ax, ay) / mx);
  if (ay > ax) r = M_PI / 2 - r;
  if (std::signbit(x)) r = M_PI - r;
  return std::signbit(y) ? -r : r;
}

}  // namespace

double fpfh_atan2_approx(double y, double x) { return atan2_approx(y, x); }

namespace {
inline int alpha_bin(double y, double x) {
  // Bin of (atan2(y, x) + pi) / (2 pi) as bin11 computes it. The approximation is off by < 1e-8
  // rad; within 1e-4 of a bin edge (6e-5 rad) the exact expression decides, so the bin always
  // equals the one from std::atan2 (tests/pipeline/registration/fpfh_test.cc).
  const double t = (atan2_approx(y, x) + M_PI) * (11.0 / (2.0 * M_PI));
  if (std::fabs(t - std::nearbyint(t)) < 1e-4) return bin11((std::atan2(y, x) + M_PI) / (2.0 * M_PI));
  const int h = static_cast<int>(t);  // t > 0 away from the edges
  return h >= 11 ? 10 : h;
}
}  // namespace

int fpfh_alpha_bin(double y, double x) { return alpha_bin(y, x); }

namespace {

}  // namespace

void FpfhOptions::validate() const {
  COTREG_CHECK(std::isfinite(radius) && radius > 0, "FpfhOptions: radius must be > 0, got " << radius);
  COTREG_CHECK(max_nn >= 2, "FpfhOptions: max_nn must be >= 2, got " << max_nn);
}

FpfhResult fpfh_compute(PointsCRef points, PointsCRef normals, const FpfhOptions& opts) {
  opts.validate();
  COTREG_CHECK(normals.rows() == points.rows(), "fpfh_compute: " << normals.rows() << " normals for " << points.rows() << " points");
  COTREG_CHECK(points.allFinite() && normals.allFinite(), "fpfh_compute: NaN/Inf in points or normals");
  const PointsF pts = points;
  const KdTree tree(pts);
  const Eigen::Index n = pts.rows();
  const float r2 = static_cast<float>(opts.radius * opts.radius);

  // One neighbourhood query per point, shared by both passes. nb_*: CSR like RadiusNeighbors.
  // Only sums run over a row, so it need not be sorted (the sort was ~15 % of FPFH's time); the
  // nearest (the point itself) comes first and is skipped.
  const RadiusNeighbors nb = radius_search(tree, pts, r2, opts.max_nn, RowOrder::kNearestFirst);

  // Pass 1: SPFH, (N, 33) in double.
  Eigen::Matrix<double, Eigen::Dynamic, kFpfhDim, Eigen::RowMajor> spfh =
      Eigen::Matrix<double, Eigen::Dynamic, kFpfhDim, Eigen::RowMajor>::Zero(n, kFpfhDim);
#pragma omp parallel for schedule(dynamic, 128)
  for (Eigen::Index i = 0; i < n; ++i) {
    const int64_t b = nb.offsets[i], e = nb.offsets[i + 1];
    if (e - b <= 1) continue;
    const double incr = 100.0 / static_cast<double>(e - b - 1);
    const Eigen::Vector3d p = pts.row(i).cast<double>(), ni = normals.row(i).cast<double>();
    for (int64_t k = b + 1; k < e; ++k) {  // k = b is the nearest (the point itself)
      const int j = nb.indices[k];
      double alpha_x;
      const Eigen::Vector4d pf = pair_features(p, ni, pts.row(j).cast<double>(), normals.row(j).cast<double>(), alpha_x);
      // A zero feature vector (coincident points / parallel normal) is alpha = atan2(0, 1) = 0.
      spfh(i, alpha_bin(pf(0), alpha_x)) += incr;
      spfh(i, 11 + bin11((pf(1) + 1.0) * 0.5)) += incr;
      spfh(i, 22 + bin11((pf(2) + 1.0) * 0.5)) += incr;
    }
  }

  // Pass 2: FPFH_i = SPFH_i + (100 / sum per block) * sum_k SPFH_k / d_ik^2.
  FpfhResult res;
  res.features = FloatMatrix::Zero(n, kFpfhDim);
  int empty = 0;
#pragma omp parallel for schedule(dynamic, 128) reduction(+ : empty)
  for (Eigen::Index i = 0; i < n; ++i) {
    const int64_t b = nb.offsets[i], e = nb.offsets[i + 1];
    if (e - b <= 1) {
      ++empty;
      continue;
    }
    double acc[kFpfhDim] = {0};
    const Eigen::Vector3d p = pts.row(i).cast<double>();
    for (int64_t k = b + 1; k < e; ++k) {
      const int j = nb.indices[k];
      const double dist = (pts.row(j).cast<double>().transpose() - p).squaredNorm();
      if (dist == 0.0) continue;
      const double* sj = spfh.row(j).data();
      const double inv = 1.0 / dist;
      for (int c = 0; c < kFpfhDim; ++c) acc[c] += sj[c] * inv;  // vectorised; block sums after
    }
    double sum[3] = {0, 0, 0};
    for (int c = 0; c < kFpfhDim; ++c) sum[c / 11] += acc[c];
    for (double& s : sum)
      if (s != 0.0) s = 100.0 / s;
    for (int c = 0; c < kFpfhDim; ++c) res.features(i, c) = static_cast<float>(acc[c] * sum[c / 11] + spfh(i, c));
  }
  res.num_empty = empty;
  return res;
}

}  // namespace cotreg

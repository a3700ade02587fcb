#include "pipeline/registration/fpfh.h"

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "common/check.h"

namespace cotreg {
namespace {

// Open3D's ComputePairFeatures: (alpha = atan2(w.n2, n1.n2), phi = v.n2, theta = n1.d/|d|, |d|),
// with the source/target roles swapped so that the smaller angle to the line is the source.
Eigen::Vector4d pair_features(const Eigen::Vector3d& p1, const Eigen::Vector3d& n1, const Eigen::Vector3d& p2,
                              const Eigen::Vector3d& n2) {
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
  result(0) = std::atan2(w.dot(n2c), n1c.dot(n2c));
  return result;
}

inline int bin11(double x) {  // x in [0, 1] → bin 0..10, clamped
  const int h = static_cast<int>(std::floor(11 * x));
  return h < 0 ? 0 : h >= 11 ? 10 : h;
}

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
  const RadiusNeighbors nb = radius_search(tree, pts, r2, opts.max_nn);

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
      const Eigen::Vector4d pf = pair_features(p, ni, pts.row(j).cast<double>(), normals.row(j).cast<double>());
      spfh(i, bin11((pf(0) + M_PI) / (2.0 * M_PI))) += incr;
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
    double sum[3] = {0, 0, 0};
    const Eigen::Vector3d p = pts.row(i).cast<double>();
    for (int64_t k = b + 1; k < e; ++k) {
      const int j = nb.indices[k];
      const double dist = (pts.row(j).cast<double>().transpose() - p).squaredNorm();
      if (dist == 0.0) continue;
      const double* sj = spfh.row(j).data();
      const double inv = 1.0 / dist;
      for (int c = 0; c < kFpfhDim; ++c) {
        const double val = sj[c] * inv;
        sum[c / 11] += val;
        acc[c] += val;
      }
    }
    for (double& s : sum)
      if (s != 0.0) s = 100.0 / s;
    for (int c = 0; c < kFpfhDim; ++c) res.features(i, c) = static_cast<float>(acc[c] * sum[c / 11] + spfh(i, c));
  }
  res.num_empty = empty;
  return res;
}

}  // namespace cotreg

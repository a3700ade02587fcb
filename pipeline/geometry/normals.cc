#include "pipeline/geometry/normals.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <vector>

#include "common/check.h"
#include "pipeline/geometry/neighbors.h"

namespace cotreg {

void NormalOptions::validate() const {
  COTREG_CHECK(std::isfinite(radius) && radius > 0, "NormalOptions: radius must be > 0, got " << radius);
  COTREG_CHECK(max_nn >= 3, "NormalOptions: max_nn must be >= 3, got " << max_nn);
  COTREG_CHECK(viewpoint.allFinite(), "NormalOptions: viewpoint must be finite");
  COTREG_CHECK(orientation != NormalOrientation::kAlongAxis || axis.norm() > 0, "NormalOptions: axis must be non-zero");
}

NormalResult normals_estimate(PointsCRef points, const NormalOptions& opts) {
  opts.validate();
  COTREG_CHECK(points.allFinite(), "normals_estimate: points contain NaN/Inf");
  const PointsF pts = points;  // contiguous copy the tree can borrow
  const KdTree tree(pts);
  const Eigen::Index n = pts.rows();
  NormalResult res;
  res.normals.resize(n, 3);
  const float r2 = static_cast<float>(opts.radius * opts.radius);
  int degenerate = 0;
#pragma omp parallel reduction(+ : degenerate)
  {
    std::vector<std::pair<uint32_t, float>> nb;
#pragma omp for schedule(dynamic, 256)
    for (Eigen::Index i = 0; i < n; ++i) {
      tree.radius_query(pts.row(i).data(), r2, opts.max_nn, &nb);
      const Eigen::Vector3d p = pts.row(i).cast<double>();
      Eigen::Vector3d normal;
      if (nb.size() < 3) {
        ++degenerate;
        normal = opts.orientation == NormalOrientation::kAlongAxis ? opts.axis.normalized() : Eigen::Vector3d::UnitZ();
        if (opts.orientation == NormalOrientation::kTowardsViewpoint && (opts.viewpoint - p).norm() > 0)
          normal = (opts.viewpoint - p).normalized();
      } else {
        // Covariance in double, centred on the neighbourhood mean.
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (const auto& [j, d] : nb) mean += pts.row(j).cast<double>().transpose();
        mean /= static_cast<double>(nb.size());
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (const auto& [j, d] : nb) {
          const Eigen::Vector3d q = pts.row(j).cast<double>().transpose() - mean;
          cov.noalias() += q * q.transpose();
        }
        cov /= static_cast<double>(nb.size());
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
        es.computeDirect(cov);
        normal = es.eigenvectors().col(0);  // smallest eigenvalue first
        if (!normal.allFinite() || normal.norm() < 0.5) {
          es.compute(cov);
          normal = es.eigenvectors().col(0);
        }
        normal.normalize();
      }
      if (opts.orientation == NormalOrientation::kTowardsViewpoint) {
        if (normal.dot(opts.viewpoint - p) < 0) normal = -normal;
      } else if (opts.orientation == NormalOrientation::kAlongAxis) {
        if (normal.dot(opts.axis) < 0) normal = -normal;
      }
      res.normals.row(i) = normal.cast<float>().transpose();
    }
  }
  res.num_degenerate = degenerate;
  return res;
}

}  // namespace cotreg

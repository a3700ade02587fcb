// Helpers shared by the pipeline tests.
#pragma once

#include <unistd.h>

#include <Eigen/Core>
#include <random>
#include <string>

#include "pipeline/geometry/point_cloud.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"

namespace cotreg::test {

// A fresh path under /tmp unique to this process and `tag`.
inline std::string temp_path(const std::string& tag) {
  return "/tmp/cotreg_test_" + std::to_string(::getpid()) + "_" + tag;
}

inline PointsF random_points(int n, uint32_t seed, float scale = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-scale, scale);
  PointsF p(n, 3);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) p(i, c) = u(rng);
  return p;
}

inline std::string data_dir() { return COTREG_DATA_DIR; }

// The cloud of `in` moved by `offset` and written to `out` as a binary double PLY: a cloud far
// from its file's origin (georeferenced) that float32 would round (cloud_coords.h).
inline void write_moved_double_ply(const std::string& in, const std::string& out,
                                   const Eigen::Vector3d& offset) {
  const PointCloud c = cloud_read(in);
  const PointsD moved = c.points.cast<double>().rowwise() + offset.transpose();
  std::string ply = "ply\nformat binary_little_endian 1.0\nelement vertex " +
                    std::to_string(c.size()) +
                    "\nproperty double x\nproperty double y\nproperty double z\nend_header\n";
  ply.append(reinterpret_cast<const char*>(moved.data()), sizeof(double) * moved.size());
  io_write_file_atomic(out, ply);
}

// 3DMatch's information matrix of source points (n, 3), as gt.info holds it: the sum of
// A_p^T A_p, A_p = [I, -2 [p]x], so that e^2 ~ the mean squared point error of a small motion.
inline Eigen::Matrix<double, 6, 6> threedmatch_info(const Eigen::MatrixX3d& p) {
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const double x = p(i, 0), y = p(i, 1), z = p(i, 2);
    Eigen::Matrix<double, 3, 6> A;
    A << 1, 0, 0, 0, 2 * z, -2 * y,  //
        0, 1, 0, -2 * z, 0, 2 * x,   //
        0, 0, 1, 2 * y, -2 * x, 0;
    info += A.transpose() * A;
  }
  return info;
}

}  // namespace cotreg::test

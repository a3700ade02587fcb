// Helpers shared by the pipeline tests.
#pragma once

#include <unistd.h>

#include <random>
#include <string>

#include "pipeline/geometry/point_cloud.h"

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

}  // namespace cotreg::test

#include "pipeline/train/supervision.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "common/check.h"
#include "common/rng.h"

namespace cotreg {
namespace {

TEST(OverlapLabels, HandMadeCase) {
  // Source at x = 0, 1, 2; target at x = 10.01, 11.5, 12.2, 20; T shifts source by +10 in x. With
  // r = 0.1 only 0 <-> 10.01 overlap (12.2 is 0.2 from the moved 2: beyond r, within sqrt(r)).
  PointsF src(3, 3), tgt(4, 3);
  src << 0, 0, 0, 1, 0, 0, 2, 0, 0;
  tgt << 10.01f, 0, 0, 11.5f, 0, 0, 12.2f, 0, 0, 20, 0, 0;
  Transform T = Transform::Identity();
  T(0, 3) = 10;
  const OverlapLabels l = overlap_labels(src, tgt, T, 0.1);
  EXPECT_EQ(l.source, (std::vector<uint8_t>{1, 0, 0}));
  EXPECT_EQ(l.target, (std::vector<uint8_t>{1, 0, 0, 0}));
  EXPECT_NEAR(l.source_ratio, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(l.target_ratio, 0.25, 1e-12);
  // Strictly within: at r = 0.5 the moved 1 is exactly 0.5 from 11.5 (exact in float): no
  // overlap; 10.01 and 12.2 are within.
  const OverlapLabels half = overlap_labels(src, tgt, T, 0.5);
  EXPECT_EQ(half.source, (std::vector<uint8_t>{1, 0, 1}));
  EXPECT_EQ(half.target, (std::vector<uint8_t>{1, 0, 1, 0}));
  EXPECT_THROW(overlap_labels(src, tgt, T, 0.0), Error);
}

TEST(GtCorrespondences, MatchesBruteForce) {
  Rng rng(3);
  PointsF src(300, 3), tgt(250, 3);
  for (int i = 0; i < 300; ++i)
    for (int k = 0; k < 3; ++k) src(i, k) = static_cast<float>(rng.uniform());
  for (int i = 0; i < 250; ++i)
    for (int k = 0; k < 3; ++k) tgt(i, k) = static_cast<float>(rng.uniform());
  Transform T = Transform::Identity();
  T(1, 3) = 0.05;
  const double r = 0.08;
  const auto pairs = gt_correspondences(src, tgt, T, r);
  const PointsF moved = transform_points(T, src);
  std::vector<std::pair<int32_t, int32_t>> brute;
  for (int i = 0; i < 300; ++i)
    for (int j = 0; j < 250; ++j)
      if ((moved.row(i) - tgt.row(j)).squaredNorm() < static_cast<float>(r * r)) brute.emplace_back(i, j);
  auto sorted = pairs;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, brute);
  EXPECT_FALSE(pairs.empty());
}

}  // namespace
}  // namespace cotreg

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

// labels[i] = 1 when some of `other` is strictly within r of row i (float distances, as the
// tree's: summed in x, y, z order).
std::vector<uint8_t> brute_labels(const PointsF& rows, const PointsF& other, float r2) {
  std::vector<uint8_t> out(rows.rows(), 0);
  for (Eigen::Index i = 0; i < rows.rows(); ++i)
    for (Eigen::Index j = 0; j < other.rows() && !out[i]; ++j) {
      float d = 0;
      for (int k = 0; k < 3; ++k) d += (rows(i, k) - other(j, k)) * (rows(i, k) - other(j, k));
      out[i] = d < r2;
    }
  return out;
}

TEST(OverlapLabels, MatchBruteForceIncludingPointsExactlyAtTheRadius) {
  // Two random halves of an 8 x 8 x 8 integer grid, the target also moved by half a step in x
  // for some cases: integer and half-integer distances are exact in float, so at r = 1 and 0.5
  // many points have their nearest exactly at r (not within: strict) and others at 0 or below.
  Rng rng(11);
  PointsF src(0, 3), tgt(0, 3);
  for (int g = 0; g < 512; ++g) {
    PointsF& to = rng.uniform() < 0.5 ? src : tgt;
    to.conservativeResize(to.rows() + 1, 3);
    to.row(to.rows() - 1) << float(g % 8), float(g / 8 % 8), float(g / 64);
  }
  PointsF jittered = tgt;
  for (Eigen::Index i = 0; i < jittered.size(); ++i)
    jittered.data()[i] += static_cast<float>(rng.uniform(-0.6, 0.6));
  for (const double shift : {0.0, 0.5}) {
    Transform T = Transform::Identity();
    T(0, 3) = shift;
    for (const PointsF* t : {&tgt, &jittered}) {
      for (const double r : {0.5, 1.0, 1.5, 0.7}) {
        const OverlapLabels l = overlap_labels(src, *t, T, r);
        const PointsF moved = transform_points(T, src);
        const float r2 = static_cast<float>(r * r);
        EXPECT_EQ(l.source, brute_labels(moved, *t, r2)) << shift << " " << r;
        EXPECT_EQ(l.target, brute_labels(*t, moved, r2)) << shift << " " << r;
      }
    }
  }
  // At r = 0.5 with the half-step shift every moved source point has target points exactly at r
  // or farther, none within: labels 0 where the unshifted ones at r = 0.5 are 1 only on an overlap.
  Transform T = Transform::Identity();
  T(0, 3) = 0.5;
  const OverlapLabels at_r = overlap_labels(src, src, T, 0.5);
  EXPECT_EQ(at_r.source, std::vector<uint8_t>(src.rows(), 0));
  EXPECT_EQ(overlap_labels(src, src, Transform::Identity(), 0.5).source,
            std::vector<uint8_t>(src.rows(), 1));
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

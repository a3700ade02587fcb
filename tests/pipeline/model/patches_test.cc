#include "pipeline/model/patches.h"

#include <gtest/gtest.h>

#include "common/check.h"
#include "common/rng.h"

namespace cotreg {
namespace {

PointsF random_points(int n, uint64_t seed) {
  Rng rng(seed);
  PointsF p(n, 3);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) p(i, k) = static_cast<float>(rng.uniform());
  return p;
}

TEST(Patches, PartitionMatchesBruteForceNearestNode) {
  const PointsF pts = random_points(500, 1), nodes = random_points(20, 2);
  const Patches p = patches_partition(pts, nodes);
  size_t total = 0;
  for (const auto& m : p.members) total += m.size();
  EXPECT_EQ(total, 500u);
  for (int i = 0; i < 500; ++i) {
    int best = 0;
    for (int j = 1; j < 20; ++j)
      if ((pts.row(i) - nodes.row(j)).squaredNorm() < (pts.row(i) - nodes.row(best)).squaredNorm()) best = j;
    EXPECT_EQ(p.point_to_node[i], best);
  }
  EXPECT_THROW(patches_partition(pts, PointsF(0, 3)), Error);
}

TEST(Patches, TruncateKeepsTheTopScoresInOrder) {
  const std::vector<int32_t> members = {0, 1, 2, 3, 4};
  const float scores[] = {0.1f, 0.9f, 0.5f, 0.9f, 0.3f};
  EXPECT_EQ(patch_truncate(members, scores, 3), (std::vector<int32_t>{1, 3, 2}));
  EXPECT_EQ(patch_truncate(members, scores, 10), (std::vector<int32_t>{1, 3, 2, 4, 0}));
  EXPECT_THROW(patch_truncate(members, scores, 0), Error);
}

// Two source patches {x = 0, 0.1} and {x = 5}; one target patch at x = 0.01 after T: patch 0's
// points both have a target point within 5 cm... only the first does (0.1 is 9 cm away).
TEST(Patches, OverlapRatiosAndVisibilityHandCase) {
  PointsF src(3, 3), tgt(2, 3), src_nodes(2, 3), tgt_nodes(1, 3);
  src << 0, 0, 0, 0.1f, 0, 0, 5, 0, 0;
  src_nodes << 0.05f, 0, 0, 5, 0, 0;
  tgt << 1.01f, 0, 0, 1.02f, 0, 0;  // T = +1 in x
  tgt_nodes << 1.0f, 0, 0;
  Transform T = Transform::Identity();
  T(0, 3) = 1.0;
  const Patches ps = patches_partition(src, src_nodes), pt = patches_partition(tgt, tgt_nodes);
  const PatchOverlap o = patch_overlap(src, ps, tgt, pt, T, 0.05);
  EXPECT_FLOAT_EQ(o.ratio_pq(0, 0), 0.5f);  // one of two points
  EXPECT_FLOAT_EQ(o.ratio_pq(1, 0), 0.0f);
  EXPECT_FLOAT_EQ(o.ratio_qp(0, 0), 1.0f);  // both target points near source point 0
  EXPECT_FLOAT_EQ(o.ratio_qp(0, 1), 0.0f);
  const std::vector<float> vis = patch_visibility(ps, {1, 0, 0});
  EXPECT_FLOAT_EQ(vis[0], 0.5f);
  EXPECT_FLOAT_EQ(vis[1], 0.0f);
  EXPECT_THROW(patch_visibility(ps, {1, 0}), Error);
}

}  // namespace
}  // namespace cotreg

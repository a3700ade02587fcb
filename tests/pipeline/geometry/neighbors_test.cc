#include "pipeline/geometry/neighbors.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "common/check.h"
#include "tests/omp_threads.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

TEST(Neighbors, RadiusSearchMatchesBruteForce) {
  const PointsF supports = test::random_points(3000, 1);
  const PointsF queries = test::random_points(500, 2);  // a different set: coarse vs fine stage
  const KdTree tree(supports);
  for (int cap : {0, 7}) {
    const RadiusNeighbors a = radius_search(tree, queries, 0.15f * 0.15f, cap);
    const RadiusNeighbors b = radius_search_brute(supports, queries, 0.15f * 0.15f, cap);
    ASSERT_EQ(a.offsets, b.offsets);
    EXPECT_EQ(a.indices, b.indices);
    EXPECT_EQ(a.dist2, b.dist2);
    EXPECT_GT(a.indices.size(), 500u);
    if (cap) {
      EXPECT_LE(a.max_count(), cap);
    }
  }
}

TEST(Neighbors, ResultsSortedAndInsideRadius) {
  const PointsF supports = test::random_points(2000, 3);
  const KdTree tree(supports);
  const float r2 = 0.04f;
  const RadiusNeighbors nb = radius_search(tree, supports, r2);
  for (std::size_t q = 0; q + 1 < nb.offsets.size(); ++q) {
    ASSERT_GE(nb.offsets[q + 1] - nb.offsets[q], 1);
    EXPECT_EQ(nb.indices[nb.offsets[q]], static_cast<int32_t>(q));  // itself, at distance 0
    for (int64_t j = nb.offsets[q]; j < nb.offsets[q + 1]; ++j) {
      EXPECT_LT(nb.dist2[j], r2);
      if (j > nb.offsets[q]) {
        EXPECT_LE(nb.dist2[j - 1], nb.dist2[j]);
      }
    }
  }
}

// kNearestFirst keeps exactly the sorted row's set (also when capped, ties by index) with the
// nearest first; only the order of the rest may differ.
TEST(Neighbors, NearestFirstRowsHoldTheSortedSet) {
  PointsF supports = test::random_points(2000, 4);
  supports.row(7) = supports.row(3);  // a duplicate: ties at distance 0 go by index
  const KdTree tree(supports);
  for (int cap : {0, 9}) {
    const RadiusNeighbors s = radius_search(tree, supports, 0.04f, cap);
    const RadiusNeighbors u = radius_search(tree, supports, 0.04f, cap, RowOrder::kNearestFirst);
    ASSERT_EQ(s.offsets, u.offsets);
    int reordered = 0;
    for (std::size_t q = 0; q + 1 < s.offsets.size(); ++q) {
      const int64_t b = s.offsets[q], e = s.offsets[q + 1];
      ASSERT_GE(e - b, 1);
      EXPECT_EQ(u.indices[b], s.indices[b]) << "query " << q;
      std::vector<std::pair<int32_t, float>> a, c;
      for (int64_t j = b; j < e; ++j) {
        a.push_back({s.indices[j], s.dist2[j]});
        c.push_back({u.indices[j], u.dist2[j]});
      }
      reordered += a != c;
      std::sort(a.begin(), a.end());
      std::sort(c.begin(), c.end());
      EXPECT_EQ(a, c) << "query " << q;
    }
    if (cap == 0) {
      EXPECT_GT(reordered, 0);  // the option does skip the sort
    }
  }
  EXPECT_EQ(radius_search(tree, supports, 0.04f, 0, RowOrder::kNearestFirst).indices[
                radius_search(tree, supports, 0.04f).offsets[7]], 3);  // the tie by index
}

TEST(Neighbors, PaddedTableUsesShadowIndex) {
  const PointsF supports = test::random_points(400, 4);
  const PointsF queries = test::random_points(50, 5);
  const KdTree tree(supports);
  const RadiusNeighbors nb = radius_search(tree, queries, 0.09f);
  const IndexMatrix pad = radius_search_padded(tree, queries, 0.09f);
  ASSERT_EQ(pad.cols(), nb.max_count());
  for (Eigen::Index q = 0; q < pad.rows(); ++q) {
    const int64_t cnt = nb.offsets[q + 1] - nb.offsets[q];
    for (Eigen::Index j = 0; j < pad.cols(); ++j)
      EXPECT_EQ(pad(q, j), j < cnt ? nb.indices[nb.offsets[q] + j] : 400);
  }
  const IndexMatrix capped = radius_search_padded(tree, queries, 0.09f, 5);
  EXPECT_EQ(capped.cols(), 5);
  EXPECT_EQ(capped.leftCols(std::min<Eigen::Index>(5, pad.cols())), pad.leftCols(std::min<Eigen::Index>(5, pad.cols())));
}

TEST(Neighbors, KnnMatchesBruteForce3DAndHighDim) {
  const PointsF supports = test::random_points(2500, 6);
  const PointsF queries = test::random_points(300, 7);
  const KdTree tree(supports);
  const KnnResult a = knn_search(tree, queries, 8);
  const KnnResult b = knn_search_brute(supports.data(), supports.rows(), queries.data(), queries.rows(), 3, 8);
  EXPECT_EQ(a.indices, b.indices);
  EXPECT_EQ(a.dist2, b.dist2);
  // 33-D (FPFH-sized) features.
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(0, 1);
  FloatMatrix feats(1000, 33), fq(100, 33);
  for (int i = 0; i < feats.size(); ++i) feats.data()[i] = u(rng);
  for (int i = 0; i < fq.size(); ++i) fq.data()[i] = u(rng);
  const KdTree ft(feats.data(), feats.rows(), 33);
  const KnnResult c = knn_search(ft, fq.data(), fq.rows(), 3);
  const KnnResult d = knn_search_brute(feats.data(), feats.rows(), fq.data(), fq.rows(), 33, 3);
  EXPECT_EQ(c.indices, d.indices);
  EXPECT_EQ(c.dist2, d.dist2);
}

TEST(Neighbors, KnnTiesAtTheKthDistanceGoToTheLowerIndex) {
  // A 6 x 6 x 6 integer grid (exact float distances): a grid point's 6 face neighbours tie at
  // distance 1, so k = 4 cuts through a tie; the tree must keep the lowest indices, as the
  // brute force (sorted by (dist2, index)) does.
  PointsF grid(216, 3);
  for (int i = 0; i < 216; ++i) grid.row(i) << float(i % 6), float(i / 6 % 6), float(i / 36);
  const KdTree tree(grid);
  for (int k : {2, 4, 9}) {
    const KnnResult a = knn_search(tree, grid, k);
    const KnnResult b = knn_search_brute(grid.data(), grid.rows(), grid.data(), grid.rows(), 3, k);
    EXPECT_EQ(a.indices, b.indices) << "k " << k;
    EXPECT_EQ(a.dist2, b.dist2) << "k " << k;
  }
}

// A 6 x 6 x 6 integer grid in shuffled row order (exact float distances, the index order
// unrelated to the tree's), queried on the grid, off it by half a step along one, two or three
// axes (2, 4 or 8 supports tie for the nearest) and at random points. The radii cut through ties
// (0.25: the half-step queries' nearest are exactly at the radius, so not within).
struct TieGrid {
  PointsF supports, queries;
  TieGrid() {
    std::vector<int> order(216);
    for (int i = 0; i < 216; ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), std::mt19937(5));
    supports.resize(216, 3);
    for (int i = 0; i < 216; ++i) {
      const int g = order[i];
      supports.row(i) << float(g % 6), float(g / 6 % 6), float(g / 36);
    }
    const PointsF rnd = test::random_points(300, 4) * 6.0f;
    queries.resize(4 * 216 + rnd.rows(), 3);
    const float offsets[4][3] = {{0, 0, 0}, {0.5f, 0, 0}, {0.5f, 0.5f, 0}, {0.5f, 0.5f, 0.5f}};
    for (int o = 0; o < 4; ++o)
      for (int i = 0; i < 216; ++i)
        for (int k = 0; k < 3; ++k) queries(o * 216 + i, k) = supports(i, k) + offsets[o][k];
    queries.bottomRows(rnd.rows()) = rnd;
  }
};

TEST(Neighbors, NearestWithinEqualsTheFirstOfTheWholeRadiusRowWithTies) {
  const TieGrid g;
  const KdTree tree(g.supports);
  for (float r2 : {0.0f, 0.25f, 0.5f, 0.75f, 1.0f, 2.0f, 3.0f, 100.0f}) {
    const RadiusNeighbors got = radius_nearest_search(tree, g.queries, r2);
    const RadiusNeighbors old =
        radius_search(tree, g.queries, r2, 1);  // whole radius, then the first
    const RadiusNeighbors ref = radius_search_brute(g.supports, g.queries, r2, 1);
    EXPECT_EQ(got.offsets, old.offsets) << "r2 " << r2;
    EXPECT_EQ(got.indices, old.indices) << "r2 " << r2;
    EXPECT_EQ(got.dist2, old.dist2) << "r2 " << r2;
    EXPECT_EQ(got.indices, ref.indices) << "r2 " << r2;
    EXPECT_EQ(got.dist2, ref.dist2) << "r2 " << r2;
  }
  // The ties are there: many half-step queries have two or more supports at their nearest distance.
  const RadiusNeighbors all = radius_search(tree, g.queries, 1.0f);
  int tied = 0;
  for (size_t q = 0; q + 1 < all.offsets.size(); ++q)
    tied += all.offsets[q + 1] - all.offsets[q] >= 2 &&
            all.dist2[all.offsets[q]] == all.dist2[all.offsets[q] + 1];
  EXPECT_GT(tied, 400);
  const PointsF none(0, 3);
  const KdTree empty(none);
  EXPECT_EQ(radius_nearest_search(empty, g.queries, 1.0f).offsets,
            std::vector<int64_t>(g.queries.rows() + 1, 0));
  EXPECT_THROW(radius_nearest_search(tree, g.queries, -1.0f), Error);
}

TEST(Neighbors, AnySearchFlagsASupportStrictlyWithinTheRadius) {
  const TieGrid g;
  const KdTree tree(g.supports);
  for (float r2 : {0.0f, 0.25f, 0.5f, 0.75f, 1.0f, 2.0f, 3.0f, 0.1f, 0.3f}) {
    const std::vector<uint8_t> got = radius_any_search(tree, g.queries, r2);
    const RadiusNeighbors ref = radius_search_brute(g.supports, g.queries, r2);
    ASSERT_EQ(got.size(), size_t(g.queries.rows()));
    int within = 0;
    for (Eigen::Index q = 0; q < g.queries.rows(); ++q) {
      ASSERT_EQ(got[q], ref.offsets[q + 1] > ref.offsets[q] ? 1 : 0)
          << "r2 " << r2 << " query " << q;
      within += got[q];
    }
    if (r2 > 0.75f) {
      EXPECT_GE(within, 4 * 216) << r2;  // the grid and all its half-step queries
    }
  }
  const PointsF none(0, 3);
  const KdTree empty(none);
  EXPECT_EQ(radius_any_search(empty, g.queries, 1.0f), std::vector<uint8_t>(g.queries.rows(), 0));
}

TEST(Neighbors, SmallAndEmptySupports) {
  PointsF two(2, 3);
  two << 0, 0, 0, 1, 0, 0;
  const KdTree tree(two);
  PointsF q(1, 3);
  q << 0.9f, 0, 0;
  const KnnResult r = knn_search(tree, q, 5);  // k > N: clipped to N
  ASSERT_EQ(r.indices.cols(), 2);
  EXPECT_EQ(r.indices(0, 0), 1);
  EXPECT_EQ(r.indices(0, 1), 0);
  const PointsF none(0, 3);
  const KdTree empty(none);
  EXPECT_EQ(radius_search(empty, q, 1.0f).indices.size(), 0u);
  EXPECT_THROW(radius_search(tree, q, -1.0f), Error);
  EXPECT_THROW(knn_search(tree, q, 0), Error);
}

TEST(Neighbors, IdenticalForOneAndTwoThreads) {
  const PointsF supports = test::random_points(5000, 9);
  const KdTree tree(supports);
  const RadiusNeighbors a = [&] { test::OmpThreads one(1); return radius_search(tree, supports, 0.01f); }();
  const RadiusNeighbors b = [&] { test::OmpThreads two(2); return radius_search(tree, supports, 0.01f); }();
  EXPECT_EQ(a.indices, b.indices);
  EXPECT_EQ(a.offsets, b.offsets);
}

}  // namespace
}  // namespace cotreg

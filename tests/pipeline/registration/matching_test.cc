#include "pipeline/registration/matching.h"

#include <gtest/gtest.h>

#include <random>

namespace cotreg {
namespace {

TEST(Matching, NearestNeighbourMutualAndTopK) {
  FloatMatrix f(4, 2), g(3, 2);
  f << 0, 0,  1, 0,  0.9f, 0.1f,  5, 5;
  g << 0.1f, 0,  1, 0.05f,  4, 4;
  MatchOptions o;
  o.mutual = false;
  const MatchResult all = features_match(f, g, o);
  ASSERT_EQ(all.corr.size(), 4u);
  EXPECT_EQ(all.corr.tgt, (std::vector<int32_t>{0, 1, 1, 2}));
  EXPECT_NEAR(all.corr.feature_dist[0], 0.1f, 1e-6);
  o.mutual = true;
  o.mutual_min_ratio = 0;
  const MatchResult mu = features_match(f, g, o);  // g1's nearest is f1, so f2 → g1 is not mutual
  EXPECT_EQ(mu.corr.src, (std::vector<int32_t>{0, 1, 3}));
  EXPECT_EQ(mu.num_mutual, 3);
  o.top_k = 2;
  const MatchResult top = features_match(f, g, o);
  EXPECT_EQ(top.corr.src, (std::vector<int32_t>{1, 0}));  // distances 0.05, 0.1
}

TEST(Matching, FallsBackToOneWayLikeOpen3D) {
  FloatMatrix f(10, 1), g(1, 1);
  for (int i = 0; i < 10; ++i) f(i, 0) = static_cast<float>(i);
  g(0, 0) = 0;
  MatchOptions o;  // mutual with min ratio 0.1: 1 mutual of 10 is enough
  EXPECT_FALSE(features_match(f, g, o).mutual_fell_back);
  o.mutual_min_ratio = 0.5;
  const MatchResult r = features_match(f, g, o);
  EXPECT_TRUE(r.mutual_fell_back);
  EXPECT_EQ(r.corr.size(), 10u);
}

}  // namespace
}  // namespace cotreg

namespace cotreg {
namespace {

TEST(Matching, GemmNearestMatchesBruteForceBothWays) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 50);  // FPFH-like magnitudes
  FloatMatrix f(700, 33), g(900, 33);
  for (int i = 0; i < f.size(); ++i) f.data()[i] = u(rng);
  for (int i = 0; i < g.size(); ++i) g.data()[i] = u(rng);
  const FeatureNN nn = features_nearest(f, g);
  const KnnResult st = knn_search_brute(g.data(), g.rows(), f.data(), f.rows(), 33, 1);
  const KnnResult ts = knn_search_brute(f.data(), f.rows(), g.data(), g.rows(), 33, 1);
  for (int i = 0; i < 700; ++i) {
    EXPECT_EQ(nn.src_to_tgt[i], st.indices(i, 0));
    EXPECT_EQ(nn.src_dist2[i], st.dist2(i, 0));
  }
  for (int j = 0; j < 900; ++j) EXPECT_EQ(nn.tgt_to_src[j], ts.indices(j, 0));
}

TEST(Matching, TiledNearestResolvesTiesByEarliestIndexLikeBruteForce) {
  // Duplicated rows on both sides (exact ties, as FPFH gives for flat patches) and sizes that
  // are not multiples of the 8 x 16 tile.
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> u(0, 4);  // coarse values: many equal distances
  FloatMatrix f(203, 33), g(317, 33);
  for (int i = 0; i < f.size(); ++i) f.data()[i] = static_cast<float>(u(rng));
  for (int i = 0; i < g.size(); ++i) g.data()[i] = static_cast<float>(u(rng));
  for (int i = 0; i < 40; ++i) f.row(100 + i) = f.row(i);
  for (int j = 0; j < 60; ++j) g.row(200 + j) = g.row(j);
  for (int j = 0; j < 20; ++j) g.row(260 + j) = f.row(j);
  const FeatureNN nn = features_nearest(f, g);
  const KnnResult st = knn_search_brute(g.data(), g.rows(), f.data(), f.rows(), 33, 1);
  const KnnResult ts = knn_search_brute(f.data(), f.rows(), g.data(), g.rows(), 33, 1);
  for (int i = 0; i < f.rows(); ++i) {
    EXPECT_EQ(nn.src_to_tgt[i], st.indices(i, 0)) << i;
    EXPECT_EQ(nn.src_dist2[i], st.dist2(i, 0)) << i;
  }
  for (int j = 0; j < g.rows(); ++j) {
    EXPECT_EQ(nn.tgt_to_src[j], ts.indices(j, 0)) << j;
    EXPECT_EQ(nn.tgt_dist2[j], ts.dist2(j, 0)) << j;
  }
}

}  // namespace
}  // namespace cotreg

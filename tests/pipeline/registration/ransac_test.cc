#include "pipeline/registration/ransac.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/metrics/metrics.h"
#include "tests/omp_threads.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

struct Synthetic {
  PointsF src, tgt;
  Eigen::Matrix4d T;
  int num_inliers;
};

// K correspondences, a fraction `ratio` of them true (noise sigma), the rest random.
Synthetic make_synthetic(int K, double ratio, uint32_t seed, float sigma = 0.005f) {
  Synthetic s;
  s.T = transform_from_rt(Eigen::AngleAxisd(0.8, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix(), {0.5, 0.2, -0.3});
  s.src = test::random_points(K, seed, 1.5f);
  s.tgt = transform_points(s.T, s.src);
  std::mt19937 rng(seed + 100);
  std::normal_distribution<float> g(0, sigma);
  std::uniform_real_distribution<float> u(-2, 2);
  s.num_inliers = static_cast<int>(ratio * K);
  for (int i = 0; i < K; ++i) {
    if (i < s.num_inliers) {
      for (int c = 0; c < 3; ++c) s.tgt(i, c) += g(rng);
    } else {
      for (int c = 0; c < 3; ++c) s.tgt(i, c) = u(rng);
    }
  }
  return s;
}

TEST(Ransac, RecoversPoseAt10PercentInliers) {
  const Synthetic s = make_synthetic(2000, 0.10, 1);
  RansacOptions o;
  o.max_correspondence_distance = 0.05;
  const RansacResult r = ransac_register(s.src, s.tgt, o);
  ASSERT_EQ(r.status, RansacStatus::kOk);
  EXPECT_LT(metrics_rre_deg(r.T, s.T), 0.5);
  EXPECT_LT(metrics_rte(r.T, s.T), 0.01);
  EXPECT_GE(r.inliers, s.num_inliers * 95 / 100);
  EXPECT_GE(r.inliers, r.inliers_hypothesis);  // the refit never loses inliers
  EXPECT_LT(r.iterations, o.max_iterations);   // confidence 0.999 stops early
  EXPECT_GT(r.valid_hypotheses, 0);
}

TEST(Ransac, ConfidenceOneRunsEveryIteration) {
  const Synthetic s = make_synthetic(500, 0.3, 2);
  RansacOptions o;
  o.max_correspondence_distance = 0.05;
  o.confidence = 1.0;
  o.max_iterations = 3000;
  const RansacResult r = ransac_register(s.src, s.tgt, o);
  EXPECT_EQ(r.iterations, 3000);
}

TEST(Ransac, IdenticalForThreadCountsAndBlockSizes) {
  const Synthetic s = make_synthetic(3000, 0.05, 3);
  RansacOptions o;
  o.max_correspondence_distance = 0.05;
  o.max_iterations = 20000;
  RansacResult ref;
  bool first = true;
  for (int threads : {1, 2}) {
    test::OmpThreads scope(threads);
    for (int block : {1, 97, 4096}) {
      o.block_size = block;
      const RansacResult r = ransac_register(s.src, s.tgt, o);
      if (first) {
        ref = r;
        first = false;
        continue;
      }
      EXPECT_EQ(r.T, ref.T) << threads << " threads, block " << block;
      EXPECT_EQ(r.iterations, ref.iterations);
      EXPECT_EQ(r.best_iteration, ref.best_iteration);
      EXPECT_EQ(r.valid_hypotheses, ref.valid_hypotheses);
    }
  }
  o.seed = 12345;
  EXPECT_NE(ransac_register(s.src, s.tgt, o).best_iteration, ref.best_iteration);  // the seed matters
}

TEST(Ransac, StatusWhenNothingCanBeFitted) {
  const Synthetic s = make_synthetic(100, 0.5, 4);
  RansacOptions o;
  EXPECT_EQ(ransac_register(s.src.topRows(2), s.tgt.topRows(2), o).status, RansacStatus::kTooFewCorrespondences);
  const PointsF same = PointsF::Ones(50, 3);  // every sample coincident: degenerate
  const RansacResult r = ransac_register(same, same, o);
  EXPECT_EQ(r.status, RansacStatus::kNoValidHypothesis);
  EXPECT_TRUE(r.T.isIdentity());
  // The names the reports print.
  EXPECT_STREQ(ransac_status_name(RansacStatus::kOk), "ok");
  EXPECT_STREQ(ransac_status_name(RansacStatus::kTooFewCorrespondences), "too_few_correspondences");
  EXPECT_STREQ(ransac_status_name(RansacStatus::kNoValidHypothesis), "no_valid_hypothesis");
  EXPECT_STREQ(ransac_status_name(RansacStatus::kNoSupport), "no_support");
  o.ransac_n = 2;
  EXPECT_THROW(ransac_register(s.src, s.tgt, o), Error);
}

TEST(Ransac, APoseOnlyItsOwnSampleSupportsIsNoEstimate) {
  RansacOptions o;
  o.max_correspondence_distance = 0.05;
  o.max_iterations = 2000;
  o.confidence = 1.0;
  // 3 true matches among 10: the sample of those three is drawn (p = 0.006 per iteration) and
  // wins, but no other match supports it (a chance inlier in the 4 m box: ~1e-5). Kabsch fits
  // any 3 matches, so 3 can be right or wrong alike: no estimate. The pose is kept for inspection.
  const Synthetic three = make_synthetic(10, 0.3, 6);
  ASSERT_EQ(three.num_inliers, 3);
  const RansacResult r = ransac_register(three.src, three.tgt, o);
  EXPECT_EQ(r.inliers, 3);
  EXPECT_EQ(r.status, RansacStatus::kNoSupport);
  EXPECT_LT(metrics_rre_deg(r.T, three.T), 1.0);
  // One match beyond the sample is support: 4 true matches among 8.
  const Synthetic four = make_synthetic(8, 0.5, 7);
  const RansacResult q = ransac_register(four.src, four.tgt, o);
  EXPECT_EQ(q.inliers, 4);
  EXPECT_EQ(q.status, RansacStatus::kOk);
  EXPECT_LT(metrics_rre_deg(q.T, four.T), 1.0);
}

TEST(Ransac, EdgeLengthCheckerRejectsInconsistentSamples) {
  // Pure outliers: with the checkers on, far fewer hypotheses are scored than without.
  const Synthetic s = make_synthetic(1000, 0.0, 5);
  RansacOptions o;
  o.max_iterations = 2000;
  o.confidence = 1.0;
  o.max_correspondence_distance = 0.05;
  const int with = ransac_register(s.src, s.tgt, o).valid_hypotheses;
  o.edge_length_similarity = 0;
  o.distance_check = false;
  const int without = ransac_register(s.src, s.tgt, o).valid_hypotheses;
  EXPECT_GT(without, 1990);  // only samples that drew an index twice (collinear) fail Kabsch
  EXPECT_LT(with, without / 10);
}

TEST(Ransac, Open3dFitnessCountsSourcePointsNearAnyTarget) {
  PointsF src(3, 3), tgt(2, 3);
  src << 0, 0, 0,  1, 0, 0,  5, 5, 5;
  tgt << 0.01f, 0, 0,  1.0f, 0.02f, 0;
  const KdTree tree(tgt);
  const Open3dScore sc = open3d_fitness(src, tree, Eigen::Matrix4d::Identity(), 0.05);
  EXPECT_EQ(sc.matched, 2);
  EXPECT_NEAR(sc.fitness, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(sc.inlier_rmse, std::sqrt((0.01 * 0.01 + 0.02 * 0.02) / 2), 1e-6);
}

// Clouds for the Open3D score: the true correspondences' endpoints plus random clutter.
struct Clouds {
  PointsF source, target;
};
Clouds make_clouds(const Synthetic& s, uint32_t seed) {
  Clouds c;
  const PointsF extra = test::random_points(800, seed, 1.5f);
  c.source.resize(s.num_inliers + extra.rows(), 3);
  c.source << s.src.topRows(s.num_inliers), extra;
  c.target = transform_points(s.T, c.source.topRows(s.num_inliers + 400));  // half the clutter overlaps
  return c;
}

TEST(Ransac, Open3dFitnessScoreRecoversPoseAndMatchesTheKdTreeScore) {
  const Synthetic s = make_synthetic(2000, 0.10, 6);
  const Clouds c = make_clouds(s, 7);
  RansacOptions o;
  o.max_correspondence_distance = 0.05;
  o.score = RansacScore::kOpen3dFitness;
  EXPECT_THROW(ransac_register(s.src, s.tgt, o), Error);  // the score needs the clouds
  const RansacResult r = ransac_register(s.src, s.tgt, RansacClouds{c.source, c.target}, o);
  ASSERT_EQ(r.status, RansacStatus::kOk);
  // The fitness saturates within about d of the true pose (coarser than correspondence inliers).
  EXPECT_LT(metrics_rre_deg(r.T, s.T), 2.0);
  EXPECT_LT(metrics_rte(r.T, s.T), 0.03);
  // The grid's score equals the k-d tree one (open3d_fitness) for the returned pose.
  const KdTree tree(c.target);
  const Open3dScore sc = open3d_fitness(c.source, tree, r.T, o.max_correspondence_distance);
  EXPECT_NEAR(r.fitness, sc.fitness, 1.0 / c.source.rows() + 1e-12);
  EXPECT_NEAR(r.fitness_rmse, sc.inlier_rmse, 1e-5);
  EXPECT_GT(r.fitness, 0.5);
}

// A target so wide that cells of d would exceed the grid's 2^24 (two points 400 m apart at
// d = 5 cm: 8000^3 cells): the cells coarsen, and the score stays the k-d tree's exactly.
TEST(Ransac, Open3dFitnessScoreIsExactWhenAWideTargetCoarsensTheGrid) {
  const Synthetic s = make_synthetic(2000, 0.10, 6);
  Clouds c = make_clouds(s, 7);
  c.target.conservativeResize(c.target.rows() + 2, 3);
  c.target.row(c.target.rows() - 2) << -200.f, -200.f, -200.f;
  c.target.row(c.target.rows() - 1) << 200.f, 200.f, 200.f;
  RansacOptions o;
  o.max_correspondence_distance = 0.05;
  o.max_iterations = 5000;
  o.score = RansacScore::kOpen3dFitness;
  const RansacResult r = ransac_register(s.src, s.tgt, RansacClouds{c.source, c.target}, o);
  ASSERT_EQ(r.status, RansacStatus::kOk);
  const Open3dScore sc = open3d_fitness(c.source, KdTree(c.target), r.T, o.max_correspondence_distance);
  EXPECT_NEAR(r.fitness, sc.fitness, 1e-12);
  EXPECT_NEAR(r.fitness_rmse, sc.inlier_rmse, 1e-5);
  EXPECT_LT(metrics_rre_deg(r.T, s.T), 2.0);
}

TEST(Ransac, Open3dFitnessScoreIdenticalForThreadCounts) {
  const Synthetic s = make_synthetic(3000, 0.05, 8);
  const Clouds c = make_clouds(s, 9);
  RansacOptions o;
  o.max_correspondence_distance = 0.05;
  o.max_iterations = 5000;
  o.score = RansacScore::kOpen3dFitness;
  std::vector<RansacResult> rs;
  for (int threads : {1, 2}) {
    test::OmpThreads scope(threads);
    rs.push_back(ransac_register(s.src, s.tgt, RansacClouds{c.source, c.target}, o));
  }
  EXPECT_EQ(rs[0].T, rs[1].T);
  EXPECT_EQ(rs[0].best_iteration, rs[1].best_iteration);
  EXPECT_EQ(rs[0].fitness, rs[1].fitness);
}

}  // namespace
}  // namespace cotreg

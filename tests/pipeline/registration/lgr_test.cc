#include "pipeline/registration/lgr.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/registration/kabsch.h"
#include "tests/omp_threads.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

Eigen::Matrix4d test_T() {
  return transform_from_rt(Eigen::AngleAxisd(0.9, Eigen::Vector3d(0.3, 1, -0.4).normalized()).toRotationMatrix(), {0.5, -0.2, 0.8});
}

// Correspondences in `groups` patches of `per` each: patches listed in `good` hold true matches
// (target = T source + Gaussian noise of `noise` m per axis); the others random targets.
struct Problem {
  PointsF src, tgt;
  Eigen::VectorXd w;
  std::vector<int32_t> group;
};
Problem make_problem(int groups, int per, const std::vector<int>& good, double noise, uint32_t seed) {
  Problem p;
  const int K = groups * per;
  p.src = test::random_points(K, seed, 2.0f);
  p.tgt = test::random_points(K, seed + 1, 2.0f);
  const PointsF moved = transform_points(test_T(), p.src);
  std::mt19937 rng(seed + 2);
  std::normal_distribution<float> n(0.0f, static_cast<float>(noise));
  p.w = Eigen::VectorXd::Constant(K, 0.5);
  for (int g = 0; g < groups; ++g)
    for (int k = 0; k < per; ++k) {
      const int i = g * per + k;
      p.group.push_back(g);
      if (std::find(good.begin(), good.end(), g) != good.end())
        for (int c = 0; c < 3; ++c) p.tgt(i, c) = moved(i, c) + n(rng);
    }
  return p;
}

double pose_error(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) { return (a - b).cwiseAbs().maxCoeff(); }

TEST(Lgr, OneCleanGroupAmongOutlierGroupsGivesTheTruePose) {
  // 30 patches of 6; patches 7, 12 and 20 are true matches (18 of 180 correspondences, 10 %).
  const Problem p = make_problem(30, 6, {7, 12, 20}, 0.0, 11);
  const LgrResult r = lgr_register(p.src, p.tgt, p.w, p.group);
  ASSERT_EQ(r.status, LgrStatus::kOk);
  EXPECT_EQ(r.hypotheses, 30);
  EXPECT_TRUE(r.best_group == 7 || r.best_group == 12 || r.best_group == 20) << r.best_group;
  EXPECT_EQ(r.inliers, 18);
  EXPECT_LT(pose_error(r.T, test_T()), 1e-5);
  // A plain weighted fit on all correspondences is far off: the 90 % outliers dominate it.
  EXPECT_GT(pose_error(kabsch_solve(p.src, p.tgt, p.w).T, test_T()), 0.1);
}

TEST(Lgr, RefinementOnTheInliersBeatsTheBestSinglePatch) {
  // Noisy true matches (2 cm): one patch's 6 points fit T roughly; the 5 refits on all 60 inliers
  // average the noise down, so the refined pose is closer than any one patch's.
  const Problem p = make_problem(20, 6, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9}, 0.02, 12);
  LgrOptions one;
  one.refinement_steps = 1;
  const LgrResult r1 = lgr_register(p.src, p.tgt, p.w, p.group, one);
  const LgrResult r5 = lgr_register(p.src, p.tgt, p.w, p.group);
  ASSERT_EQ(r1.status, LgrStatus::kOk);
  ASSERT_EQ(r5.status, LgrStatus::kOk);
  EXPECT_EQ(r1.best_group, r5.best_group);
  EXPECT_EQ(r1.inliers, r1.hypothesis_inliers);  // no refinement
  EXPECT_GE(r5.inliers, r5.hypothesis_inliers);
  const double e1 = pose_error(r1.T, test_T()), e5 = pose_error(r5.T, test_T());
  EXPECT_LT(e5, 0.5 * e1) << "single patch " << e1 << ", refined " << e5;
  EXPECT_LT(e5, 0.02);
}

// Inliers and the squared residuals of T over all correspondences, as the acceptance rule
// counts them (|T s - t| < r).
struct Counted {
  int inliers = 0;
  double rmse = 0;
  std::vector<double> mask;
};
Counted count_inliers(const Eigen::Matrix4d& T, const Problem& p, double r) {
  Counted c;
  const PointsF moved = transform_points(T, p.src);
  double sq = 0;
  for (Eigen::Index k = 0; k < p.src.rows(); ++k) {
    const double d2 = (moved.row(k) - p.tgt.row(k)).cast<double>().squaredNorm();
    c.mask.push_back(d2 < r * r ? 1.0 : 0.0);
    if (d2 < r * r) {
      ++c.inliers;
      sq += d2;
    }
  }
  c.rmse = c.inliers ? std::sqrt(sq / c.inliers) : 0;
  return c;
}

TEST(Lgr, EqualInlierCountsGoToTheLowerRmseNotTheLowerGroupId) {
  // Patch 11: 5 exact matches. Patch 2: 5 matches 3 cm off along x (its fit is T shifted 3 cm).
  // 5 more exact matches in groups of one (no hypothesis). Both fits count all 15 (within
  // 10 cm): patch 11's with 5 residuals of 3 cm, RMSE 3 cm / sqrt(3); patch 2's with 10, RMSE
  // 3 cm x sqrt(2/3). So 11 wins, though an exact tie would go to the lower id 2.
  Problem p = make_problem(4, 5, {0, 1, 2}, 0.0, 21);
  for (int k = 0; k < 5; ++k) p.group[k] = 11;
  for (int k = 5; k < 10; ++k) p.group[k] = 25 + k;
  for (int k = 10; k < 15; ++k) p.tgt(k, 0) += 0.03f;
  LgrOptions one;
  one.refinement_steps = 1;
  const LgrResult r = lgr_register(p.src, p.tgt, p.w, p.group, one);
  EXPECT_EQ(r.hypotheses, 3);  // patches 2, 3 (outliers) and 11
  EXPECT_EQ(r.best_group, 11);
  EXPECT_EQ(r.inliers, 15);
  EXPECT_NEAR(r.inlier_rmse, 0.03 / std::sqrt(3.0), 1e-6);
  EXPECT_LT(pose_error(r.T, test_T()), 1e-5);
}

TEST(Lgr, ARefitThatWouldLoseInliersIsNotTaken) {
  // Group 0: 6 exact matches (weight 1). Group 1: 3 matches 9 cm off along x with weight 100.
  // Group 2: 6 matches 5 cm off along -x (weight 1). Group 0's fit has all 15 inliers (10 cm);
  // the weighted refit on them follows the heavy group (about 8.5 cm along x), which puts group
  // 2 at 13.5 cm: 9 inliers. So the refinement stops and keeps group 0's fit.
  Problem p = make_problem(3, 6, {0, 1, 2}, 0.0, 22);
  for (int k = 6; k < 9; ++k) {
    p.tgt(k, 0) += 0.09f;
    p.w[k] = 100;
  }
  for (int k = 9; k < 12; ++k) p.group[k] = 3;  // outside group 1: random targets, too few to fit
  for (int k = 9; k < 12; ++k) p.tgt.row(k) = test::random_points(1, 100 + k, 2.0f);
  for (int k = 12; k < 18; ++k) p.tgt(k, 0) -= 0.05f;
  for (int k = 0; k < 18; ++k)
    if (k < 6 || k >= 12) p.w[k] = 1;
  p.w.segment(9, 3).setConstant(1e-3);
  const Counted before = count_inliers(test_T(), p, 0.1);
  ASSERT_EQ(before.inliers, 15);
  Eigen::VectorXd wm = p.w.cwiseProduct(Eigen::Map<const Eigen::VectorXd>(before.mask.data(), 18));
  const Eigen::Matrix4d refit = kabsch_solve(p.src, p.tgt, wm).T;
  ASSERT_EQ(count_inliers(refit, p, 0.1).inliers, 9);  // what taking the refit would give
  const LgrResult r = lgr_register(p.src, p.tgt, p.w, p.group);
  ASSERT_EQ(r.status, LgrStatus::kOk);
  EXPECT_EQ(r.best_group, 0);
  EXPECT_EQ(r.hypothesis_inliers, 15);
  EXPECT_EQ(r.inliers, 15);
  EXPECT_LT(pose_error(r.T, test_T()), 1e-5);
}

TEST(Lgr, EachRefitWeightsByThePreviousFitsInliers) {
  // Noisy true matches (4 cm per axis, near the 10 cm radius) among outliers: the inlier set
  // changes from fit to fit. Each result for refinement_steps = s equals the recurrence
  // T_s = weighted Kabsch on weights x inliers(T_{s-1}), T_1 the best group's fit, while the
  // count does not drop.
  const Problem p = make_problem(24, 6, {0, 1, 2, 3, 4, 5, 6, 7}, 0.04, 3);
  LgrOptions o;
  o.refinement_steps = 1;
  const LgrResult r1 = lgr_register(p.src, p.tgt, p.w, p.group, o);
  ASSERT_EQ(r1.status, LgrStatus::kOk);
  Eigen::Matrix4d T = r1.T;
  Counted cur = count_inliers(T, p, o.acceptance_radius);
  int mask_changes = 0;
  for (int steps = 2; steps <= 5; ++steps) {
    const Eigen::VectorXd wm = p.w.cwiseProduct(Eigen::Map<const Eigen::VectorXd>(cur.mask.data(), cur.mask.size()));
    const Eigen::Matrix4d next = kabsch_solve(p.src, p.tgt, wm).T;
    const Counted c = count_inliers(next, p, o.acceptance_radius);
    ASSERT_GE(c.inliers, cur.inliers) << "step " << steps << ": the recurrence would stop here";
    mask_changes += c.mask != cur.mask;
    T = next;
    cur = c;
    o.refinement_steps = steps;
    const LgrResult r = lgr_register(p.src, p.tgt, p.w, p.group, o);
    EXPECT_LT(pose_error(r.T, T), 1e-9) << "refinement_steps " << steps;
    EXPECT_EQ(r.inliers, cur.inliers) << "refinement_steps " << steps;
  }
  EXPECT_GE(mask_changes, 2);  // else the masks would not tell the steps apart
}

TEST(Lgr, TripletsFindThePoseWhereEachPatchIsMostlyOutliers) {
  // 20 patches of 8; in patches 0-9 only the first 3 are true matches (62 % outliers inside
  // every patch): one weighted fit per patch is wrong, the triplets of a patch hold the true one.
  Problem p = make_problem(20, 8, {}, 0.0, 18);
  const PointsF moved = transform_points(test_T(), p.src);
  for (int g = 0; g < 10; ++g)
    for (int k = 0; k < 3; ++k) p.tgt.row(g * 8 + k) = moved.row(g * 8 + k);
  const LgrResult fit = lgr_register(p.src, p.tgt, p.w, p.group);
  EXPECT_GT(pose_error(fit.T, test_T()), 0.1);
  LgrOptions o;
  o.local = LgrLocal::kTriplets;
  const LgrResult tri = lgr_register(p.src, p.tgt, p.w, p.group, o);
  ASSERT_EQ(tri.status, LgrStatus::kOk);
  EXPECT_EQ(tri.hypotheses, 20 * 56);  // every triplet of every patch (random ones are not degenerate)
  EXPECT_LT(tri.best_group, 10);
  EXPECT_EQ(tri.inliers, 30);
  EXPECT_LT(pose_error(tri.T, test_T()), 1e-5);
  // Only the local_top most confident members are drawn from: with the true matches made the
  // least confident of each patch and local_top 5, no triplet holds three of them.
  for (int g = 0; g < 20; ++g)
    for (int k = 0; k < 8; ++k) p.w[g * 8 + k] = k < 3 ? 0.1 : 0.9;
  o.local_top = 5;
  EXPECT_GT(pose_error(lgr_register(p.src, p.tgt, p.w, p.group, o).T, test_T()), 0.1);
}

TEST(Lgr, SmallGroupsGiveNoHypothesisAndFallBackToAllCorrespondences) {
  // Groups of 2: no hypothesis; the peer's degenerate case fits all (here all true) matches.
  const Problem p = make_problem(10, 2, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9}, 0.0, 13);
  const LgrResult r = lgr_register(p.src, p.tgt, p.w, p.group);
  EXPECT_EQ(r.status, LgrStatus::kAllCorrespondences);
  EXPECT_EQ(r.hypotheses, 0);
  EXPECT_EQ(r.best_group, -1);
  EXPECT_LT(pose_error(r.T, test_T()), 1e-5);
  EXPECT_EQ(r.inliers, 20);
  // Groups of exactly min_group (3) do give one hypothesis each.
  const Problem q = make_problem(10, 3, {4}, 0.0, 19);
  const LgrResult rq = lgr_register(q.src, q.tgt, q.w, q.group);
  EXPECT_EQ(rq.status, LgrStatus::kOk);
  EXPECT_EQ(rq.hypotheses, 10);
  EXPECT_EQ(rq.best_group, 4);
}

TEST(Lgr, TooFewCorrespondencesFail) {
  const Problem p = make_problem(1, 2, {0}, 0.0, 14);
  EXPECT_EQ(lgr_register(p.src, p.tgt, p.w, p.group).status, LgrStatus::kFailed);
  EXPECT_EQ(lgr_register(PointsF(0, 3), PointsF(0, 3), Eigen::VectorXd(0), {}).status, LgrStatus::kFailed);
  // The names the reports print.
  EXPECT_STREQ(lgr_status_name(LgrStatus::kOk), "ok");
  EXPECT_STREQ(lgr_status_name(LgrStatus::kAllCorrespondences), "all_correspondences");
  EXPECT_STREQ(lgr_status_name(LgrStatus::kFailed), "failed");
}

TEST(Lgr, TiesGoToTheLowerGroupIdAndResultsDoNotDependOnThreads) {
  // Group 9 holds a copy of group 3's true matches: the same fit, inliers and RMSE, so the
  // lower id wins. Group ids need not be contiguous: renumbered 3 -> 41 and 9 -> 40, 40 wins.
  Problem p = make_problem(16, 5, {3}, 0.0, 15);
  p.src.middleRows(45, 5) = p.src.middleRows(15, 5);
  p.tgt.middleRows(45, 5) = p.tgt.middleRows(15, 5);
  LgrResult r1, r2;
  {
    test::OmpThreads one(1);
    r1 = lgr_register(p.src, p.tgt, p.w, p.group);
  }
  {
    test::OmpThreads two(2);
    r2 = lgr_register(p.src, p.tgt, p.w, p.group);
  }
  EXPECT_EQ(r1.best_group, 3);
  EXPECT_EQ(r2.best_group, 3);
  EXPECT_EQ(r1.T, r2.T);
  EXPECT_EQ(r1.inliers, r2.inliers);
  for (auto& g : p.group) g = g == 3 ? 41 : g == 9 ? 40 : g;
  EXPECT_EQ(lgr_register(p.src, p.tgt, p.w, p.group).best_group, 40);
}

TEST(Lgr, ZeroWeightsDoNotVote) {
  // A patch of outliers with zero weight cannot fit; with all weights zero nothing fits.
  Problem p = make_problem(4, 6, {1}, 0.0, 16);
  for (int k = 0; k < 6; ++k) p.w[k] = 0;
  const LgrResult r = lgr_register(p.src, p.tgt, p.w, p.group);
  ASSERT_EQ(r.status, LgrStatus::kOk);
  EXPECT_EQ(r.hypotheses, 3);
  EXPECT_EQ(r.best_group, 1);
  EXPECT_EQ(lgr_register(p.src, p.tgt, Eigen::VectorXd::Zero(24), p.group).status, LgrStatus::kFailed);
}

TEST(Lgr, BadInputIsAClearError) {
  const Problem p = make_problem(3, 4, {0}, 0.0, 17);
  std::vector<int32_t> short_groups(p.group.begin(), p.group.end() - 1);
  EXPECT_THROW(lgr_register(p.src, p.tgt, p.w, short_groups), Error);
  PointsF nan_src = p.src;
  nan_src(2, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(lgr_register(nan_src, p.tgt, p.w, p.group), Error);
  Eigen::VectorXd neg = p.w;
  neg[0] = -1;
  EXPECT_THROW(lgr_register(p.src, p.tgt, neg, p.group), Error);
  std::vector<int32_t> neg_group = p.group;
  neg_group[0] = -2;
  EXPECT_THROW(lgr_register(p.src, p.tgt, p.w, neg_group), Error);
  LgrOptions bad;
  bad.min_group = 2;
  EXPECT_THROW(lgr_register(p.src, p.tgt, p.w, p.group, bad), Error);
  bad = {};
  bad.acceptance_radius = 0;
  EXPECT_THROW(bad.validate(), Error);
  bad = {};
  bad.refinement_steps = 0;
  EXPECT_THROW(bad.validate(), Error);
  bad = {};
  bad.local_top = 17;
  EXPECT_THROW(bad.validate(), Error);
}

}  // namespace
}  // namespace cotreg

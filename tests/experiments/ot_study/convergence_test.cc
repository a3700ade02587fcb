// Part (a)'s record of one run (experiments/ot_study/convergence.h) on a small hand-made problem.
#include "experiments/ot_study/convergence.h"

#include <gtest/gtest.h>

#include <cmath>

namespace cotreg {
namespace {

using MatD = ot::Mat<double>;
using VecD = ot::Vec<double>;
using MatchSet = std::set<std::pair<int, int>>;

// 5 x 4: row i and column i (i < 4) are the cheapest pair; marginals summing to 2 and 3.
OtProblem small_problem() {
  OtProblem p;
  p.Cpq = MatD::Constant(5, 4, 1.0);
  for (int i = 0; i < 4; ++i) p.Cpq(i, i) = 0.1 * i;
  p.Cp.resize(5, 5);
  p.Cq.resize(4, 4);
  for (int i = 0; i < 5; ++i)
    for (int k = 0; k < 5; ++k) p.Cp(i, k) = 0.1 * std::abs(i - k);
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 4; ++k) p.Cq(i, k) = 0.1 * std::abs(i - k);
  p.mu = VecD::Constant(5, 0.4);
  p.nu = VecD::Constant(4, 0.75);
  p.options.eps = 0.05;
  p.options.tau = 1.0;
  p.options.n_outer = 3;
  p.options.n_inner = 7;  // no tolerance: every inner loop runs all 7 half-steps
  return p;
}

CoarseTruth diagonal_truth() {
  CoarseTruth t;
  t.overlap = MatD::Zero(5, 4);
  t.node_dist = MatD::Constant(5, 4, 1.0);
  for (int i = 0; i < 4; ++i) t.overlap(i, i) = 0.5, t.node_dist(i, i) = 0.1;
  t.pos_overlap = 0.1;
  t.dist_radius = 0.4;
  return t;
}

TEST(OtStudyConvergence, AgreementIsTheJaccardIndexOfTheMatchSets) {
  const MatchSet a = {{0, 0}, {1, 1}, {2, 2}}, b = {{0, 0}, {1, 1}, {3, 3}};
  EXPECT_DOUBLE_EQ(ot_study_agreement(a, b), 2.0 / 4.0);  // 2 shared of 4 distinct
  EXPECT_DOUBLE_EQ(ot_study_agreement(a, a), 1.0);
  EXPECT_DOUBLE_EQ(ot_study_agreement(a, {}), 0.0);
  EXPECT_DOUBLE_EQ(ot_study_agreement({}, {}), 1.0);
}

// The record's figures against the final plan and the options, computed here.
TEST(OtStudyConvergence, RunRecordsTheFinalPlansMarginalDeviationStepsAndAgreement) {
  const OtProblem p = small_problem();
  const TracedForward f = ot_study_forward(p, p.options);
  const nlohmann::json j = ot_study_convergence_run(diagonal_truth(), f, nullptr, true);
  const MatD& G = f.result.plan;
  const double dev = ((G.rowwise().sum() - p.mu).cwiseAbs().sum() +
                      (G.colwise().sum().transpose() - p.nu).cwiseAbs().sum()) /
                     (p.mu.sum() + p.nu.sum());
  EXPECT_NEAR(j["marginal_dev"].get<double>(), dev, 1e-12);
  EXPECT_GT(dev, 1e-3);  // the deviation is not 0 (KL-relaxed marginals), so the denominator shows
  const int outer = p.options.resolved_outer_count();
  EXPECT_EQ(j["inner_steps_total"].get<int>(), outer * p.options.n_inner);
  EXPECT_EQ(j["outer_steps_at_cap"].get<int>(), outer);
  EXPECT_EQ(j["history"].size(), static_cast<size_t>(outer));
  EXPECT_GE(j["inner_residual_max"].get<double>(), j["inner_residual_last"].get<double>());
  // The matches and their quality against the diagonal truth.
  const MatchSet mine = ot_study_match_set(j["match_list"]);
  ASSERT_FALSE(mine.empty());
  EXPECT_EQ(j["matches"].get<size_t>(), mine.size());
  int diagonal = 0;
  for (const auto& [i, jj] : mine) diagonal += i == jj;
  EXPECT_DOUBLE_EQ(j["ir_overlap"].get<double>(), double(diagonal) / mine.size());
  EXPECT_DOUBLE_EQ(j["ir_dist"].get<double>(), double(diagonal) / mine.size());
  // Agreement: 1 against itself (no reference), n / (n + 1) against a reference with one more
  // match.
  EXPECT_DOUBLE_EQ(j["agreement"].get<double>(), 1.0);
  MatchSet more = mine;
  more.insert({4, 3});
  ASSERT_EQ(more.size(), mine.size() + 1);
  const nlohmann::json k = ot_study_convergence_run(diagonal_truth(), f, &more, false);
  EXPECT_DOUBLE_EQ(k["agreement"].get<double>(), double(mine.size()) / (mine.size() + 1));
  EXPECT_FALSE(k.contains("history"));
}

}  // namespace
}  // namespace cotreg

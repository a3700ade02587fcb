// Tests of the OT-gradient study's pieces (experiments/ot_study): the coarse problem is the one
// cotreg_match solves, the match-quality and comparison measures, the gradient runs, resuming.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>

#include "common/rng.h"
#include "experiments/ot_study/items.h"
#include "experiments/ot_study/ot_grad.h"
#include "experiments/ot_study/ot_problem.h"
#include "ot/costs.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/pairs.h"
#include "pipeline/model/model_io.h"
#include "pipeline/model/patches.h"
#include "pipeline/model/register_learned.h"

namespace cotreg {
namespace {

using MatD = ot::Mat<double>;
using VecD = ot::Vec<double>;

// The first 3DMatch pair through the shipped model.
struct Forwarded {
  CotregModel model;
  CotregForward fwd;
  Transform T;
};
const Forwarded& forwarded() {
  static const Forwarded f = [] {
    Forwarded r;
    r.model = cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v0.bin");
    const PairEntry e = pairs_convert_dataset(std::string(COTREG_DATA_DIR) + "/3dmatch").front();
    const PointCloud s = register_learned_voxelise(r.model, cloud_read(e.source)),
                     t = register_learned_voxelise(r.model, cloud_read(e.target));
    ag::Tape tape;
    ag::NoGradGuard no_grad(tape);
    r.fwd = cotreg_forward(tape, r.model, s.points, t.points);
    r.T = e.T;
    return r;
  }();
  return f;
}

TEST(OtStudyProblem, CoarseProblemGivesTheCoarseMatchesOfCotregMatch) {
  const Forwarded& f = forwarded();
  const OtProblem p = ot_study_coarse_problem(f.model, f.fwd);
  EXPECT_EQ(p.rows(), f.fwd.ns_src);
  EXPECT_EQ(p.cols(), f.fwd.ns_tgt);
  const auto r = ot::coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, p.options);
  std::set<std::pair<int, int>> ours, theirs;
  for (const auto& m : ot::extract_mutual(r.log_plan, ot::PlanScale::Log)) ours.insert({m.i, m.j});
  for (const auto& m : cotreg_match(f.model, f.fwd).coarse) theirs.insert({m.i, m.j});
  ASSERT_FALSE(theirs.empty());
  EXPECT_EQ(ours, theirs);
}

TEST(OtStudyProblem, SwitchesGiveUniformMarginalsAndNoStructureWeight) {
  CotregModel m = forwarded().model;
  m.config.overlap_marginals = false;
  m.config.structural_matching = false;
  const OtProblem p = ot_study_coarse_problem(m, forwarded().fwd);
  EXPECT_EQ(p.mu.minCoeff(), 1.0);
  EXPECT_EQ(p.nu.maxCoeff(), 1.0);
  EXPECT_EQ(p.options.xi2, 0.0);
}

TEST(OtStudyProblem, PointProblemSamplesTheRequestedSizeDeterministically) {
  const Forwarded& f = forwarded();
  const OtProblem a = ot_study_point_problem(f.model, f.fwd, 50, 3), b = ot_study_point_problem(f.model, f.fwd, 50, 3);
  EXPECT_EQ(a.rows(), 50);
  EXPECT_EQ(a.cols(), 50);
  EXPECT_EQ(a.Cpq, b.Cpq);
  EXPECT_GT((a.Cpq - ot_study_point_problem(f.model, f.fwd, 50, 4).Cpq).norm(), 0.0);
  EXPECT_GT(a.mu.minCoeff(), 0.0);
  EXPECT_LT(a.mu.maxCoeff(), 1.0);
}

TEST(OtStudyProblem, TruthOverlapIsInUnitRangeAndHasPositives) {
  const Forwarded& f = forwarded();
  const CoarseTruth t = ot_study_coarse_truth(f.model, f.fwd, f.T);
  EXPECT_GE(t.overlap.minCoeff(), 0.0);
  EXPECT_LE(t.overlap.maxCoeff(), 1.0);
  EXPECT_GT((t.overlap.array() >= t.pos_overlap).count(), 0);
  EXPECT_NEAR(t.dist_radius, f.model.config.backbone.pyramid.voxel(f.model.config.backbone.pyramid.num_stages - 1), 1e-12);
}

// The point problem's marginals are the overlap scores of its own side's points: every mu is the
// sigmoid of a source point's logit, every nu a target point's (point_logits: source rows, then
// target rows), and its solver options are the fine level's.
TEST(OtStudyProblem, PointProblemTakesEachSidesScoresAndTheFineOptions) {
  const Forwarded& f = forwarded();
  CotregModel m = f.model;
  m.config.fine_ot.tau = 0.123;  // apart from the coarse level's
  const OtProblem p = ot_study_point_problem(m, f.fwd, 50, 3);
  std::set<double> src, tgt;
  for (int64_t r = 0; r < f.fwd.n_src + f.fwd.n_tgt; ++r)
    (r < f.fwd.n_src ? src : tgt)
        .insert(1.0 / (1.0 + std::exp(-double(f.fwd.point_logits.data()[r]))));
  int mu_src = 0, nu_tgt = 0;
  for (long i = 0; i < p.mu.size(); ++i) mu_src += src.count(p.mu[i]);
  for (long j = 0; j < p.nu.size(); ++j) nu_tgt += tgt.count(p.nu[j]);
  EXPECT_EQ(mu_src, p.mu.size());
  EXPECT_EQ(nu_tgt, p.nu.size());
  EXPECT_EQ(p.options.tau, 0.123);
  EXPECT_NE(ot_study_coarse_problem(m, f.fwd).options.tau, 0.123);
}

// The truth's overlap is the mean of both directions' patch overlap ratios (o_ij = (r^j_i + r^i_j)
// / 2, as cotreg_loss), its node distances |T p_i - q_j| with the source moved by the ground truth.
TEST(OtStudyProblem, TruthIsTheTwoSidedOverlapAndTheDistanceUnderTheGroundTruth) {
  const Forwarded& f = forwarded();
  const CoarseTruth t = ot_study_coarse_truth(f.model, f.fwd, f.T);
  const PatchOverlap po = patch_overlap(
      f.fwd.src_points, patches_partition(f.fwd.src_points, f.fwd.src_nodes), f.fwd.tgt_points,
      patches_partition(f.fwd.tgt_points, f.fwd.tgt_nodes), f.T, f.model.config.pos_radius);
  const MatD both = 0.5 * (po.ratio_pq + po.ratio_qp.transpose()).cast<double>();
  EXPECT_GT((po.ratio_pq.transpose() - po.ratio_qp).cwiseAbs().maxCoeff(),
            0.01);  // the two sides differ here
  EXPECT_LT((t.overlap - both).cwiseAbs().maxCoeff(), 1e-6);
  double worst = 0;
  for (int64_t i = 0; i < f.fwd.ns_src; ++i)
    for (int64_t j = 0; j < f.fwd.ns_tgt; ++j) {
      const Eigen::Vector3d p = f.fwd.src_nodes.row(i).cast<double>().transpose(),
                            q = f.fwd.tgt_nodes.row(j).cast<double>().transpose();
      worst =
          std::max(worst, std::abs(t.node_dist(i, j) -
                                   (f.T.block<3, 3>(0, 0) * p + f.T.block<3, 1>(0, 3) - q).norm()));
    }
  EXPECT_LT(worst, 1e-4);
}

TEST(OtStudyMatchQuality, CountsEachDefinition) {
  CoarseTruth t;
  t.overlap = MatD::Zero(2, 2);
  t.overlap(0, 0) = 0.5;   // positive
  t.overlap(1, 1) = 0.05;  // overlapping, below 0.1
  t.node_dist = MatD::Constant(2, 2, 1.0);
  t.node_dist(0, 0) = 0.1;
  t.pos_overlap = 0.1;
  t.dist_radius = 0.4;
  const std::vector<ot::Match<double>> m = {{0, 0, 0.0}, {1, 1, 0.0}, {0, 1, 0.0}, {1, 0, 0.0}};
  const MatchQuality q = ot_study_match_quality(m, t);
  EXPECT_EQ(q.matches, 4);
  EXPECT_DOUBLE_EQ(q.ir_overlap, 0.25);
  EXPECT_DOUBLE_EQ(q.pir, 0.5);
  EXPECT_DOUBLE_EQ(q.ir_dist, 0.25);
  t.overlap(0, 1) = 0.1;  // exactly the threshold: a positive (o_ij >= 0.1, as the coarse loss)
  EXPECT_DOUBLE_EQ(ot_study_match_quality(m, t).ir_overlap, 0.5);
  EXPECT_EQ(ot_study_match_quality({}, t).matches, 0);
}

TEST(OtStudyCompare, CosineAndNormRatio) {
  VecD a(2), b(2);
  a << 1, 0;
  b << 0, 2;
  EXPECT_NEAR(ot_study_compare(a, b).cos, 0.0, 1e-15);
  EXPECT_NEAR(ot_study_compare(a, b).ratio, 2.0, 1e-15);
  EXPECT_NEAR(ot_study_compare(a, VecD(-3 * a)).cos, -1.0, 1e-15);
  EXPECT_EQ(ot_study_compare(VecD(VecD::Zero(2)), b).ratio, 0.0);
}

// A small random problem with a well-conditioned solver: the two exact gradients agree.
OtProblem random_problem(int n, uint64_t seed) {
  Rng rng(seed);
  MatD f(n, 4), g(n, 4), p(n, 3), q(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 4; ++k) f(i, k) = rng.normal(), g(i, k) = rng.normal();
    for (int k = 0; k < 3; ++k) p(i, k) = rng.uniform(), q(i, k) = rng.uniform();
  }
  OtProblem o;
  o.Cpq = ot::cost_feature(f, g);
  o.Cp = ot::cost_structure(p, f, 0.1);
  o.Cq = ot::cost_structure(q, g, 0.1);
  o.mu = VecD::Constant(n, 0.6);
  o.nu = VecD::Constant(n, 0.7);
  o.options.eps = 0.05;
  o.options.tau = 1.0;
  o.options.n_outer = 3;
  return o;
}

TEST(OtStudyGradient, UnrolledMatchesImplicitWhenInnerLoopsConverge) {
  OtProblem p = random_problem(12, 5);
  ot::CoupledOtOptions o = p.options;
  o.n_inner = 4000;
  o.inner_tol = 1e-13;
  MatD W = MatD::Ones(12, 12);
  W(0, 1) = -3;
  const TracedForward f = ot_study_forward(p, o);
  const GradComparison c = ot_study_compare(ot_study_backward(p, f, W, ot::GradMode::Unrolled).grad,
                                            ot_study_backward(p, f, W, ot::GradMode::Implicit).grad);
  EXPECT_NEAR(c.cost.cos, 1.0, 1e-6);
  EXPECT_NEAR(c.cost.ratio, 1.0, 1e-5);
  EXPECT_NEAR(c.marginals.cos, 1.0, 1e-6);
  EXPECT_NEAR(c.structure.cos, 1.0, 1e-6);
}

TEST(OtStudyGradient, TimesAndTraceAreReported) {
  const OtProblem p = random_problem(10, 6);
  const GradRun g = ot_study_gradient(p, p.options, MatD::Ones(10, 10), ot::GradMode::Unrolled, 1, true);
  EXPECT_GT(g.forward_s, 0.0);
  EXPECT_GT(g.backward_s, 0.0);
  EXPECT_NEAR(g.trace_mb, p.options.resolved_outer_count() * 100 * 8 / (1024.0 * 1024.0), 1e-12);
  EXPECT_EQ(g.grad.cost.size(), 100);
  EXPECT_EQ(g.grad.marginals.size(), 20);
  EXPECT_EQ(g.grad.structure.size(), 200);
  // the loss <W, Gamma> (W = 1: the plan's mass), the inner half-steps of every outer step, the
  // last step's larger fixed-point residual
  const TracedForward f = ot_study_forward(p, p.options);
  EXPECT_NEAR(g.loss, f.result.plan.sum(), 1e-12 * f.result.plan.sum());
  int steps = 0;
  for (const auto& h : f.result.history) steps += h.inner_steps;
  EXPECT_EQ(g.inner_steps_total, steps);
  EXPECT_EQ(steps, p.options.resolved_outer_count() * p.options.n_inner);
  EXPECT_EQ(g.inner_residual, std::max(f.result.history.back().res_u, f.result.history.back().res_v));
}

TEST(OtStudyItems, ComputesOnceThenReusesTheFinishedItem) {
  Experiment e;
  e.name = "ot-study-test";
  e.dir = testing::TempDir();
  std::remove((e.dir + "/items.jsonl").c_str());
  int calls = 0;
  auto compute = [&] {
    ++calls;
    return nlohmann::json{{"v", calls}};
  };
  EXPECT_EQ(experiment_item_or(e, "x", compute)["v"], 1);
  EXPECT_EQ(experiment_item_or(e, "x", compute)["v"], 1);
  EXPECT_EQ(experiment_item_or(e, "y", compute)["v"], 2);
  EXPECT_EQ(calls, 2);
  EXPECT_EQ(e.items.size(), 2u);
  std::remove((e.dir + "/items.jsonl").c_str());
}

}  // namespace
}  // namespace cotreg

#include "ot/coupled.h"

#include "common/check.h"
#include "ot/costs.h"
#include "ot/extract.h"
#include "ot/gw.h"
#include "ot/lse.h"
#include "tests/error_message.h"

#include <gtest/gtest.h>

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include <limits>
#include <random>
#include <string>

namespace cotreg::ot {
namespace {

Mat<double> gaussian(long n, long d, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> Z(0, 1);
  Mat<double> X(n, d);
  for (long t = 0; t < X.size(); ++t) X.data()[t] = Z(rng);
  return X;
}
Mat<double> sqdist_over_max(const Mat<double>& X) {
  Mat<double> D = cost_euclidean<double>(X, X).array().square().matrix();
  return D / D.maxCoeff();
}
Mat<double> reversed_rows(const Mat<double>& X) { return X.colwise().reverse(); }

// POT's test_gromov template: a 2-D Gaussian sample and its reversed copy; GW alone
// (xi1 = 0) must recover the reversal permutation, as must the coupled problem with features.
TEST(CoupledOt, GwOnReversedCopyRecoversReversal) {
  const long n = 10;
  const Mat<double> xs = gaussian(n, 2, 42), xt = reversed_rows(xs);
  const Mat<double> Cp = sqdist_over_max(xs), Cq = sqdist_over_max(xt);
  const Vec<double> mu = Vec<double>::Constant(n, 1.0 / n);
  CoupledOtOptions o;
  o.xi1 = 0;
  o.schedule = Schedule::Const;  // GW weight from the first step (with the ramp, step 0 has C = 0)
  o.eps = 0.001;
  const auto r = coupled_ot<double>(Mat<double>::Zero(n, n), Cp, Cq, mu, mu, o);
  ASSERT_EQ(r.status, CoupledStatus::Ok);
  for (const auto& m : extract_row_argmax(r.plan, PlanScale::Linear)) EXPECT_EQ(m.j, n - 1 - m.i);
  EXPECT_EQ(extract_mutual(r.plan, PlanScale::Linear).size(), size_t(n));
  EXPECT_NEAR(r.plan.sum(), 1.0, 0.05);  // tau = 5: mass close to the marginals'

  // with features (noisy copy of the reversed descriptors) and the paper's defaults
  const Mat<double> f = gaussian(n, 16, 7), g = reversed_rows(f) + 0.3 * gaussian(n, 16, 8);
  const Mat<double> Cpq = cost_feature<double>(f, g);
  const auto r2 = coupled_ot<double>(Cpq, cost_structure<double>(xs, f, 0.1), cost_structure<double>(xt, g, 0.1),
                                     Vec<double>::Constant(n, 0.9), Vec<double>::Constant(n, 0.9),
                                     CoupledOtOptions::paper());
  for (const auto& m : extract_row_argmax(r2.log_plan, PlanScale::Log)) EXPECT_EQ(m.j, n - 1 - m.i);
}

TEST(CoupledOt, ConvergedInnerLoopsReachTheFixedPoint) {
  const long N = 12, M = 10;
  const Mat<double> X = gaussian(N, 3, 1), Y = gaussian(M, 3, 2);
  const Mat<double> f = gaussian(N, 8, 3), g = gaussian(M, 8, 4);
  CoupledOtOptions o;
  o.eps = 0.05;
  o.n_outer = 4;
  o.n_inner = 200000;
  o.inner_tol = 1e-13;
  const auto r = coupled_ot<double>(cost_feature<double>(f, g), cost_structure<double>(X, f, 0.1),
                                    cost_structure<double>(Y, g, 0.1), Vec<double>::Constant(N, 0.8),
                                    Vec<double>::Constant(M, 0.7), o);
  for (const auto& h : r.history) {
    EXPECT_LT(h.res_u, 1e-8);
    EXPECT_LT(h.res_v, 1e-8);
    EXPECT_LT(h.inner_steps, o.n_inner);  // stopped by the tolerance, not the cap
  }
  // eps-scaling changes the path, not the fixed point of each step when it is converged
  CoupledOtOptions s = o;
  s.eps_scaling_stages = 2;
  const auto rs = coupled_ot<double>(cost_feature<double>(f, g), cost_structure<double>(X, f, 0.1),
                                     cost_structure<double>(Y, g, 0.1), Vec<double>::Constant(N, 0.8),
                                     Vec<double>::Constant(M, 0.7), s);
  EXPECT_LE((rs.plan - r.plan).cwiseAbs().maxCoeff(), 1e-9 * r.plan.maxCoeff());
}

TEST(CoupledOt, EpsScalingRunsEachStageAtItsEpsFromTheRescaledPotentials) {
  // One outer step (xi2 = 0: log_K = log G^0 - Cpq / eps at every eps) with 2 stages of 7
  // half-steps each at eps 10^2 and 10 times the final eps, then 7 at eps; u = eps log_u is
  // carried between stages. Unconverged on purpose: each stage's start shows in the plan.
  const long N = 9, M = 7;
  const Mat<double> f = gaussian(N, 8, 41), g = gaussian(M, 8, 42), X = gaussian(N, 3, 43), Y = gaussian(M, 3, 44);
  const Mat<double> Cpq = cost_feature<double>(f, g);
  const Vec<double> mu = Vec<double>::Constant(N, 0.8), nu = Vec<double>::Constant(M, 0.6);
  CoupledOtOptions o;
  o.eps = 0.02;
  o.xi2 = 0;
  o.outer_count = 1;
  o.n_inner = 7;
  o.eps_scaling_stages = 2;
  o.eps_scaling_factor = 10;
  const auto r = coupled_ot<double>(Cpq, cost_structure<double>(X, f, 0.1), cost_structure<double>(Y, g, 0.1), mu, nu, o);
  ASSERT_EQ(r.status, CoupledStatus::Ok);

  const Vec<double> log_mu = mu.array().log().matrix(), log_nu = nu.array().log().matrix();
  const Mat<double> log_G0 = log_mu.replicate(1, M) + log_nu.transpose().replicate(N, 1);
  Vec<double> u = Vec<double>::Zero(N), v = Vec<double>::Zero(M);
  double prev = o.eps;
  Mat<double> log_K;
  for (double e : {2.0, 0.2, 0.02}) {  // eps 10^2 eps, 10 eps, eps
    u *= prev / e;
    v *= prev / e;
    log_K = log_G0 - Cpq / e;
    coupled_inner_loop<double>(log_K, log_mu, log_nu, o.tau / (o.tau + e), InnerUpdate::Alternating, o.n_inner, 0.0,
                               u, v, nullptr, nullptr, nullptr);
    prev = e;
  }
  const Mat<double> log_G1 = (log_K.colwise() + u).rowwise() + v.transpose();
  EXPECT_LT((r.log_plan - log_G1).cwiseAbs().maxCoeff(), 1e-10 * log_G1.cwiseAbs().maxCoeff());
  // and it is not the unscaled step's plan
  CoupledOtOptions plain = o;
  plain.eps_scaling_stages = 0;
  const auto r0 = coupled_ot<double>(Cpq, cost_structure<double>(X, f, 0.1), cost_structure<double>(Y, g, 0.1), mu, nu, plain);
  EXPECT_GT((r0.log_plan - r.log_plan).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(CoupledOt, AlternatingToleranceWaitsForAVHalfStep) {
  // u already at its fixed point for the given v, v far from its own: the first (u) half-step
  // changes nothing, but the loop may stop only once a u and a v half-step have both run.
  const long N = 6, M = 5;
  const Mat<double> f = gaussian(N, 4, 51), g = gaussian(M, 4, 52);
  const Mat<double> log_K = -cost_feature<double>(f, g) / 0.1;
  const Vec<double> log_mu = Vec<double>::Constant(N, std::log(0.5)), log_nu = Vec<double>::Constant(M, std::log(0.4));
  const double rho = 5.0 / 5.1;
  Vec<double> v = Vec<double>::LinSpaced(M, -2, 2), u, lse;
  lse_rows(log_K, v, lse);
  half_step(log_mu, lse, rho, u);
  const Vec<double> v0 = v;
  double du = NAN, dv = NAN;
  const int steps = coupled_inner_loop<double>(log_K, log_mu, log_nu, rho, InnerUpdate::Alternating, 100000, 1e-9, u, v,
                                               &du, &dv, nullptr);
  EXPECT_GE(steps, 2);
  EXPECT_GT((v - v0).cwiseAbs().maxCoeff(), 0.1);
  EXPECT_LT(std::max(du, dv), 1e-9);
}

TEST(CoupledOt, HistoryObjectivesAreTheirDefinitions) {
  // E = xi1 W + xi2_k GW + tau (KL_row + KL_col) and E_xi2_end the same at the last step's
  // xi2 (k = N_O with the inclusive count: xi2 itself), E_entropic = E + eps negent.
  const long N = 10, M = 8;
  const Mat<double> f = gaussian(N, 8, 53), g = gaussian(M, 8, 54), X = gaussian(N, 3, 55), Y = gaussian(M, 3, 56);
  CoupledOtOptions o;
  o.eps = 0.02;
  o.n_outer = 4;
  o.xi1 = 0.7;
  o.xi2 = 1.3;
  const auto r = coupled_ot<double>(cost_feature<double>(f, g), cost_structure<double>(X, f, 0.1),
                                    cost_structure<double>(Y, g, 0.1), Vec<double>::Constant(N, 0.8),
                                    Vec<double>::Constant(M, 0.6), o);
  ASSERT_EQ(r.history.size(), 5u);
  for (size_t t = 0; t < r.history.size(); ++t) {
    const auto& h = r.history[t];
    EXPECT_DOUBLE_EQ(h.xi2, o.xi2 * double(t) / o.n_outer);
    const double kl = o.tau * (h.KL_row + h.KL_col);
    EXPECT_NEAR(h.E, o.xi1 * h.W + h.xi2 * h.GW + kl, 1e-12 * std::abs(h.E)) << t;
    EXPECT_NEAR(h.E_xi2_end, o.xi1 * h.W + o.xi2 * h.GW + kl, 1e-12 * std::abs(h.E_xi2_end)) << t;
    EXPECT_NEAR(h.E_entropic, h.E + o.eps * h.negent, 1e-12 * std::abs(h.E_entropic)) << t;
  }
}

TEST(CoupledOt, LargeTauGivesTheBalancedMarginals) {
  const long N = 9, M = 8;
  const Mat<double> f = gaussian(N, 8, 21), g = gaussian(M, 8, 22), X = gaussian(N, 3, 23), Y = gaussian(M, 3, 24);
  Vec<double> mu = Vec<double>::Constant(N, 1.0 / N), nu = Vec<double>::Constant(M, 1.0 / M);
  CoupledOtOptions o;
  o.eps = 0.05;
  o.n_outer = 3;
  o.n_inner = 200000;
  o.inner_tol = 1e-12;
  double prev = 1e300;
  for (double tau : {1.0, 1e2, 1e4, 1e7}) {
    o.tau = tau;
    const auto r = coupled_ot<double>(cost_feature<double>(f, g), cost_structure<double>(X, f, 0.1),
                                      cost_structure<double>(Y, g, 0.1), mu, nu, o);
    const double err = r.history.back().row_l1 + r.history.back().col_l1;
    EXPECT_LT(err, prev) << tau;
    prev = err;
  }
  EXPECT_LT(prev, 1e-6);
}

TEST(CoupledOt, OneAndTwoThreadsGiveIdenticalPlans) {
#ifdef COTREG_HAVE_OPENMP
  const long N = 300, M = 290;  // above the LSE threading threshold and 2^24 GEMM flops
  const Mat<double> f = gaussian(N, 8, 5), g = gaussian(M, 8, 6);
  const Mat<double> X = gaussian(N, 3, 7), Y = gaussian(M, 3, 8);
  const Mat<double> Cpq = cost_feature<double>(f, g), Cp = cost_structure<double>(X, f, 0.1),
                    Cq = cost_structure<double>(Y, g, 0.1);
  CoupledOtOptions o;
  o.n_outer = 2;
  o.n_inner = 40;
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const auto r1 = coupled_ot<double>(Cpq, Cp, Cq, Vec<double>::Constant(N, 0.5), Vec<double>::Constant(M, 0.5), o);
  omp_set_num_threads(2);
  const auto r2 = coupled_ot<double>(Cpq, Cp, Cq, Vec<double>::Constant(N, 0.5), Vec<double>::Constant(M, 0.5), o);
  o.eps = 0.05;  // dense lists: the scaling-domain (absorbed kernel) path
  omp_set_num_threads(1);
  const auto r3 = coupled_ot<double>(Cpq, Cp, Cq, Vec<double>::Constant(N, 0.5), Vec<double>::Constant(M, 0.5), o);
  omp_set_num_threads(2);
  const auto r4 = coupled_ot<double>(Cpq, Cp, Cq, Vec<double>::Constant(N, 0.5), Vec<double>::Constant(M, 0.5), o);
  omp_set_num_threads(saved);
  EXPECT_EQ((r1.log_plan - r2.log_plan).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((r3.log_plan - r4.log_plan).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(r1.history.back().h_objective_only);  // the last step's <H, G> is threaded too
  EXPECT_EQ(r1.history.back().E, r2.history.back().E);
  EXPECT_EQ(r3.history.back().E, r4.history.back().E);
#else
  GTEST_SKIP() << "built without OpenMP: thread-count determinism cannot be exercised";
#endif
}

TEST(CoupledOt, FinalHOnlyAddsHAndLeavesPlanAndHistoryUnchanged) {
  // Without final_h the last step evaluates <H, G> on the plan's non-zeros and forms no H; with
  // it, res.H is H of the final plan. Everything else must agree: the plan bit for bit, the
  // history exactly except the last step's GW terms (to rounding).
  const long N = 60, M = 50;
  const Mat<double> f = gaussian(N, 8, 15), g = gaussian(M, 8, 16);
  const Mat<double> X = gaussian(N, 3, 17), Y = gaussian(M, 3, 18);
  const Mat<double> Cpq = cost_feature<double>(f, g), Cp = cost_structure<double>(X, f, 0.1),
                    Cq = cost_structure<double>(Y, g, 0.1);
  const Vec<double> mu = Vec<double>::Constant(N, 0.5), nu = Vec<double>::Constant(M, 0.6);
  CoupledOtOptions o;
  o.n_outer = 5;
  const auto a = coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o);
  o.final_h = true;
  const auto b = coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o);
  ASSERT_EQ(a.history.size(), b.history.size());
  const auto &la = a.history.back(), &lb = b.history.back();
  ASSERT_TRUE(la.h_objective_only) << "the last plan must be sparse here (" << la.plan_nnz << " non-zeros)";
  EXPECT_FALSE(lb.h_objective_only);
  EXPECT_TRUE(lb.h_sparse);
  EXPECT_EQ(la.h_nnz, lb.h_nnz);
  EXPECT_EQ(a.H.size(), 0);
  ASSERT_EQ(b.H.rows(), N);
  ASSERT_EQ(b.H.cols(), M);
  const Mat<double> H = gw_h<double>(Cp, Cq, b.plan);
  EXPECT_LE((b.H - H).cwiseAbs().maxCoeff(), 1e-12 * H.cwiseAbs().maxCoeff());
  EXPECT_EQ((a.log_plan - b.log_plan).cwiseAbs().maxCoeff(), 0.0);
  for (size_t t = 0; t + 1 < a.history.size(); ++t) {
    EXPECT_EQ(a.history[t].E, b.history[t].E) << t;
    EXPECT_EQ(a.history[t].GW, b.history[t].GW) << t;
  }
  EXPECT_GT(la.GW, 0.0);
  EXPECT_NEAR(la.GW, lb.GW, 1e-12 * lb.GW);
  EXPECT_NEAR(la.GW, (H.array() * b.plan.array()).sum(), 1e-12 * lb.GW);
  EXPECT_NEAR(la.E, lb.E, 1e-12 * std::abs(lb.E));
  EXPECT_EQ(la.W, lb.W);
  EXPECT_EQ(la.mass, lb.mass);
}

TEST(CoupledOt, ZeroOverlapEntryGivesEmptyRowAtPaperEps) {
  const long N = 8, M = 7;
  const Mat<double> f = gaussian(N, 8, 9), g = gaussian(M, 8, 10), X = gaussian(N, 3, 11), Y = gaussian(M, 3, 12);
  Vec<double> mu = Vec<double>::Constant(N, 0.6);
  mu[3] = 0;
  const auto r = coupled_ot<double>(cost_feature<double>(f, g), cost_structure<double>(X, f, 0.1),
                                    cost_structure<double>(Y, g, 0.1), mu, Vec<double>::Constant(M, 0.6),
                                    CoupledOtOptions::paper());
  ASSERT_EQ(r.status, CoupledStatus::Ok);
  EXPECT_TRUE(r.plan.allFinite());
  EXPECT_FALSE(r.log_plan.array().isNaN().any());
  EXPECT_EQ(r.plan.row(3).sum(), 0.0);
}

TEST(CoupledOt, BadInputThrowsWithAClearMessage) {
  const long N = 5, M = 4;
  const Mat<double> Cpq = Mat<double>::Constant(N, M, 0.5), Cp = Mat<double>::Identity(N, N),
                    Cq = Mat<double>::Identity(M, M);
  const Vec<double> mu = Vec<double>::Constant(N, 0.5), nu = Vec<double>::Constant(M, 0.5);
  const CoupledOtOptions o;
  Mat<double> bad = Cpq;
  bad(0, 0) = NAN;
  EXPECT_THROW(coupled_ot<double>(bad, Cp, Cq, mu, nu, o), Error);
  Mat<double> badp = Cp;
  badp(1, 2) = INFINITY;
  EXPECT_THROW(coupled_ot<double>(Cpq, badp, Cq, mu, nu, o), Error);
  Vec<double> neg = mu;
  neg[1] = -1;
  EXPECT_THROW(coupled_ot<double>(Cpq, Cp, Cq, neg, nu, o), Error);
  EXPECT_THROW(coupled_ot<double>(Cpq, Cp, Cq, mu, Vec<double>::Zero(M), o), Error);
  EXPECT_THROW(coupled_ot<double>(Cpq, Cq, Cp, mu, nu, o), Error);       // Cp / Cq swapped
  EXPECT_THROW(coupled_ot<double>(Cpq, Cp, Cq, nu, mu, o), Error);       // marginals swapped
  for (const bool p_side : {true, false}) {  // Cp or Cq not square: refused up front, naming it
    const Mat<double> ap = p_side ? Mat<double>::Identity(N + 1, N) : Cp, aq = p_side ? Cq : Mat<double>::Identity(M, M + 1);
    const std::string msg =
        test::error_message([&] { coupled_ot<double>(Cpq, ap, aq, mu, nu, o); });
    EXPECT_NE(msg.find(p_side ? "Cp is 6x5, expected 5x5" : "Cq is 4x5, expected 4x4"),
              std::string::npos)
        << msg;
  }
  try {
    coupled_ot<double>(Cpq, Cp, Cq, mu, Vec<double>::Zero(M), o);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("all zero"), std::string::npos) << e.what();
  }
  CoupledOtOptions b = o;
  b.eps = -1;
  EXPECT_THROW(coupled_ot<double>(Cpq, Cp, Cq, mu, nu, b), Error);
  b = o;
  b.n_inner = 0;
  EXPECT_THROW(coupled_ot<double>(Cpq, Cp, Cq, mu, nu, b), Error);
  b = o;
  b.tau = INFINITY;
  EXPECT_THROW(b.validate(), Error);
}

// A workspace past max_workspace_bytes is refused before anything is allocated, naming the
// problem's size; exactly the bound runs. A negative bound is an invalid option.
TEST(CoupledOt, AWorkspaceBeyondMaxWorkspaceBytesIsRefusedUpFront) {
  const long N = 20, M = 30;
  const Mat<double> X = gaussian(N, 3, 1), Y = gaussian(M, 3, 2);
  const Mat<double> Cpq = cost_euclidean<double>(X, Y), Cp = sqdist_over_max(X), Cq = sqdist_over_max(Y);
  const Vec<double> mu = Vec<double>::Constant(N, 0.5), nu = Vec<double>::Constant(M, 0.5);
  CoupledOtOptions o;
  o.n_outer = 2;
  o.max_workspace_bytes = coupled_ot_workspace_bytes<double>(N, M) - 1;
  const std::string msg = test::error_message([&] { coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o); });
  EXPECT_EQ(msg.rfind("coupled_ot: a 20 x 30 problem needs about 0.00 GiB of workspace, more than the 0.00 GiB of "
                      "max_workspace_bytes", 0), 0u) << msg;
  o.max_workspace_bytes += 1;
  EXPECT_EQ(coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o).status, CoupledStatus::Ok);
  o.max_workspace_bytes = -1;
  EXPECT_NE(test::error_message([&] { o.validate(); }).find("max_workspace_bytes must be >= 0"), std::string::npos);
}

// coupled_ot_workspace_bytes bounds what the solver reports holding, in double and float, for a
// dense plan (eps 0.1), the paper's sparse one (eps 0.001), with and without final_h: a matrix
// added to the solver without the bound would fail here. At least half of it is used.
TEST(CoupledOt, WorkspaceBoundCoversTheReportedWorkspace) {
  for (const long N : {24L, 70L}) {
    const long M = N + 9;
    const Mat<double> X = gaussian(N, 3, 3), Y = gaussian(M, 3, 4);
    const Mat<double> Cpq = cost_euclidean<double>(X, Y), Cp = sqdist_over_max(X), Cq = sqdist_over_max(Y);
    const Vec<double> mu = Vec<double>::Constant(N, 0.5), nu = Vec<double>::Constant(M, 0.5);
    for (const double eps : {0.1, 0.001})
      for (const bool final_h : {false, true}) {
        CoupledOtOptions o;
        o.eps = eps;
        o.n_outer = 3;
        o.final_h = final_h;
        const double held_d = double(coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o).workspace_bytes);
        const double held_f = double(coupled_ot<float>(Cpq.cast<float>(), Cp.cast<float>(), Cq.cast<float>(),
                                                       mu.cast<float>(), nu.cast<float>(), o)
                                         .workspace_bytes);
        EXPECT_LE(held_d, coupled_ot_workspace_bytes<double>(N, M)) << N << " " << eps << " " << final_h;
        EXPECT_GE(held_d, 0.5 * coupled_ot_workspace_bytes<double>(N, M)) << N << " " << eps << " " << final_h;
        EXPECT_LE(held_f, coupled_ot_workspace_bytes<float>(N, M)) << N << " " << eps << " " << final_h;
        EXPECT_GE(held_f, 0.5 * coupled_ot_workspace_bytes<float>(N, M)) << N << " " << eps << " " << final_h;
      }
  }
}

TEST(CoupledOt, EmptySetGivesEmptyPlanWithStatus) {
  const auto r = coupled_ot<double>(Mat<double>(0, 4), Mat<double>(0, 0), Mat<double>::Identity(4, 4),
                                    Vec<double>(0), Vec<double>::Constant(4, 0.5), CoupledOtOptions{});
  EXPECT_EQ(r.status, CoupledStatus::EmptyInput);
  EXPECT_EQ(r.plan.rows(), 0);
  EXPECT_EQ(r.plan.cols(), 4);
}

}  // namespace
}  // namespace cotreg::ot

namespace cotreg::ot {
namespace {

// Finite costs whose C / eps leaves the double range cannot give a plan: the solver returns with
// the NonFinite status and its message instead of an Ok plan of NaNs (or an exception).
TEST(CoupledOt, CostsBeyondTheRangeOfCOverEpsGiveTheNonFiniteStatus) {
  const long N = 4, M = 3;
  Mat<double> Cpq = Mat<double>::Constant(N, M, 0.5);
  Cpq(1, 2) = -1e306;  // / eps 1e-3: -1e309 overflows to -inf
  const Mat<double> Cp = Mat<double>::Zero(N, N), Cq = Mat<double>::Zero(M, M);
  const auto r = coupled_ot<double>(Cpq, Cp, Cq, Vec<double>::Constant(N, 0.5), Vec<double>::Constant(M, 0.5),
                                    CoupledOtOptions{});
  EXPECT_EQ(r.status, CoupledStatus::NonFinite);
  EXPECT_STREQ(to_string(r.status), "non-finite plan");
  EXPECT_NE(r.message.find("NaN or Inf"), std::string::npos) << r.message;
}

// Costs in [0, 1] at eps 1e-17: the potentials reach ~1e17 (and grow), log_u + log_v + log_K
// cancels catastrophically, and the plan is meaningless. The solver says so (status
// PrecisionLoss, a message naming eps, the bound and the type) instead of returning it as Ok.
// In float the bound is 2^20: eps 1e-7 is past it, the paper's 1e-3 is not.
TEST(CoupledOt, TinyEpsReportsPrecisionLoss) {
  const long N = 5, M = 4;
  const Mat<double> X = gaussian(N, 3, 21), Y = gaussian(M, 3, 22);
  const Mat<double> Cpq = cost_euclidean<double>(X, Y) / cost_euclidean<double>(X, Y).maxCoeff();
  const Mat<double> Cp = sqdist_over_max(X), Cq = sqdist_over_max(Y);
  const Vec<double> mu = Vec<double>::Constant(N, 0.5), nu = Vec<double>::Constant(M, 0.5);
  CoupledOtOptions o;
  o.n_outer = 3;
  o.n_inner = 20;
  o.eps = 1e-17;
  const auto r = coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o);
  EXPECT_EQ(r.status, CoupledStatus::PrecisionLoss);
  EXPECT_STREQ(to_string(r.status), "precision lost");
  for (const char* part : {"eps = 1e-17", "double", "raise eps or scale the costs down"})
    EXPECT_NE(r.message.find(part), std::string::npos) << part << " in " << r.message;
  o.eps = 1e-3;
  EXPECT_EQ(coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o).status, CoupledStatus::Ok);
  const Mat<float> Cpqf = Cpq.cast<float>(), Cpf = Cp.cast<float>(), Cqf = Cq.cast<float>();
  const Vec<float> muf = mu.cast<float>(), nuf = nu.cast<float>();
  EXPECT_EQ(coupled_ot<float>(Cpqf, Cpf, Cqf, muf, nuf, o).status, CoupledStatus::Ok);
  o.eps = 1e-7;
  const auto rf = coupled_ot<float>(Cpqf, Cpf, Cqf, muf, nuf, o);
  EXPECT_EQ(rf.status, CoupledStatus::PrecisionLoss);
  EXPECT_NE(rf.message.find("float"), std::string::npos) << rf.message;
}

// eps = 1e-40 is a subnormal float (and 1e-310 a subnormal double): -C / eps would give a NaN
// plan. Refused up front, naming eps and the type; the same eps in double runs.
TEST(CoupledOt, EpsThatIsNotANormalNumberOfTheTypeIsRefused) {
  const long N = 4, M = 3;
  const Mat<double> Cpq = Mat<double>::Constant(N, M, 0.5), Cp = Mat<double>::Zero(N, N),
                    Cq = Mat<double>::Zero(M, M);
  const Vec<double> mu = Vec<double>::Constant(N, 0.5), nu = Vec<double>::Constant(M, 0.5);
  CoupledOtOptions o;
  o.n_outer = 2;
  o.eps = 1e-40;
  const std::string msg = test::error_message([&] {
    coupled_ot<float>(Cpq.cast<float>(), Cp.cast<float>(), Cq.cast<float>(), mu.cast<float>(),
                      nu.cast<float>(), o);
  });
  EXPECT_NE(msg.find("coupled_ot: eps = 1e-40 is not a normal positive float"), std::string::npos)
      << msg;
  o.eps = 1e-310;
  const std::string msg_d =
      test::error_message([&] { coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o); });
  EXPECT_NE(msg_d.find("is not a normal positive double"), std::string::npos) << msg_d;
}

// n_outer = INT_MAX made N_O + 1 overflow (std::length_error from reserve), k_start = INT_MAX
// made k_start + it wrap to a negative xi2_k with status Ok: each count is bounded.
TEST(CoupledOt, OuterCountsThatWouldOverflowAreRefused) {
  const CoupledOtOptions base;
  const int big = std::numeric_limits<int>::max();
  CoupledOtOptions o = base;
  o.n_outer = big;
  EXPECT_NE(test::error_message([&] { o.validate(); }).find("n_outer must be in [1, 1000000]"),
            std::string::npos);
  o = base;
  o.outer_count = big;
  EXPECT_NE(test::error_message([&] { o.validate(); }).find("outer_count must be in [1, 1000000]"),
            std::string::npos);
  o = base;
  o.k_start = big;
  o.outer_count = 3;
  EXPECT_NE(test::error_message([&] { o.validate(); }).find("k_start must be in [0, 1000000]"),
            std::string::npos);
  o = base;  // the largest accepted values do not overflow either
  o.n_outer = o.k_start = CoupledOtOptions::kMaxOuterSteps;
  EXPECT_NO_THROW(o.validate());
  EXPECT_EQ(o.resolved_outer_count(), CoupledOtOptions::kMaxOuterSteps + 1);
}

}  // namespace
}  // namespace cotreg::ot

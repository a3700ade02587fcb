// Gradient checks of coupled_ot_backward in double on N, M <= 8 (central differences), and the
// unrolled gradient converging to the implicit one as the inner iterations grow.
#include "ot/coupled_grad.h"

#include <gtest/gtest.h>

#include <functional>
#include <random>
#include <string>

#include "common/check.h"

namespace cotreg::ot {
namespace {

struct Problem {
  Mat<double> Cpq, Cp, Cq, W;  // W: the loss weights, L = sum W o G
  Vec<double> mu, nu;
};

Problem make_problem(long N, long M, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  auto rnd = [&](long r, long c) {
    Mat<double> X(r, c);
    for (long t = 0; t < X.size(); ++t) X.data()[t] = U(rng);
    return X;
  };
  Problem p;
  p.Cpq = rnd(N, M);
  p.Cp = rnd(N, N);
  p.Cp = (p.Cp + p.Cp.transpose()).eval() * 0.5;
  p.Cq = rnd(M, M);
  p.Cq = (p.Cq + p.Cq.transpose()).eval() * 0.5;
  p.W = rnd(N, M) - Mat<double>::Constant(N, M, 0.5);
  p.mu = (0.3 + 0.7 * rnd(N, 1).array()).matrix();
  p.nu = (0.3 + 0.7 * rnd(M, 1).array()).matrix();
  return p;
}

double loss(const Problem& p, const CoupledOtOptions& o) {
  const auto r = coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o);
  return (r.plan.array() * p.W.array()).sum();
}

CoupledOtGrads<double> grads(const Problem& p, const CoupledOtOptions& o, GradMode mode, int checkpoint_every = 1) {
  CoupledOtTrace<double> tr;
  tr.checkpoint_every = checkpoint_every;
  const auto r = coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o, &tr);
  return coupled_ot_backward<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o, r, tr, p.W, Mat<double>(), mode);
}

// Central differences of the loss w.r.t. every entry of every input; max error relative to
// max(1, |grad|).
double gradcheck(Problem p, const CoupledOtOptions& o, const CoupledOtGrads<double>& g, double h) {
  double worst = 0;
  auto check = [&](double* x, long n, const double* an) {
    for (long t = 0; t < n; ++t) {
      const double x0 = x[t];
      x[t] = x0 + h;
      const double lp = loss(p, o);
      x[t] = x0 - h;
      const double lm = loss(p, o);
      x[t] = x0;
      const double fd = (lp - lm) / (2 * h);
      worst = std::max(worst, std::abs(fd - an[t]) / std::max(1.0, std::abs(fd)));
    }
  };
  check(p.Cpq.data(), p.Cpq.size(), g.dCpq.data());
  check(p.Cp.data(), p.Cp.size(), g.dCp.data());
  check(p.Cq.data(), p.Cq.size(), g.dCq.data());
  check(p.mu.data(), p.mu.size(), g.dmu.data());
  check(p.nu.data(), p.nu.size(), g.dnu.data());
  return worst;
}

CoupledOtOptions small_options() {
  CoupledOtOptions o;
  o.eps = 0.05;
  o.tau = 1.0;
  o.n_outer = 3;
  o.n_inner = 12;
  return o;
}

TEST(CoupledGrad, UnrolledMatchesFiniteDifferencesPaperVariant) {
  const Problem p = make_problem(6, 5, 1);
  const CoupledOtOptions o = small_options();
  EXPECT_LT(gradcheck(p, o, grads(p, o, GradMode::Unrolled), 1e-6), 1e-8);
}

TEST(CoupledGrad, UnrolledMatchesFiniteDifferencesForEverySwitch) {
  const Problem p = make_problem(5, 4, 2);
  std::vector<std::pair<const char*, CoupledOtOptions>> cases;
  CoupledOtOptions o = CoupledOtOptions::entropic();
  o.eps = 0.05;
  o.n_outer = 3;
  o.n_inner = 8;
  cases.push_back({"entropic (normalised, joint, no prox)", o});
  o = small_options();
  o.warm_start = false;
  o.inner_update = InnerUpdate::Joint;
  o.h_factor = 2;
  cases.push_back({"cold start, joint, h 2", o});
  o = small_options();
  o.marginals = Marginals::Normalised;
  o.schedule = Schedule::Const;
  o.xi1 = 0.7;
  o.n_inner = 7;  // odd: ends on a u half-step
  cases.push_back({"normalised, const schedule, odd N_I", o});
  o = small_options();
  o.eps = 0.01;
  o.tau = 5;
  cases.push_back({"eps 0.01 tau 5", o});
  for (const auto& [name, opt] : cases)
    EXPECT_LT(gradcheck(p, opt, grads(p, opt, GradMode::Unrolled), 1e-6), 1e-8) << name;
}

TEST(CoupledGrad, CheckpointingGivesTheSameGradient) {
  const Problem p = make_problem(7, 6, 3);
  CoupledOtOptions o = small_options();
  o.n_outer = 5;  // 6 outer steps
  const auto a = grads(p, o, GradMode::Unrolled, 1), b = grads(p, o, GradMode::Unrolled, 4);
  EXPECT_EQ((a.dCpq - b.dCpq).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((a.dCp - b.dCp).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((a.dmu - b.dmu).cwiseAbs().maxCoeff(), 0.0);
  const auto c = grads(p, o, GradMode::Implicit, 1), d = grads(p, o, GradMode::Implicit, 4);
  EXPECT_EQ((c.dCq - d.dCq).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((c.dnu - d.dnu).cwiseAbs().maxCoeff(), 0.0);
}

// Both shapes: the implicit backward solves its (N + M) system through the smaller side's
// Schur complement, the (M, M) one when M <= N and the (N, N) one when N < M.
TEST(CoupledGrad, ImplicitMatchesFiniteDifferencesOfConvergedSolver) {
  for (const auto& [N, M] : {std::pair<long, long>{8, 6}, {5, 8}}) {
    SCOPED_TRACE(std::to_string(N) + " x " + std::to_string(M));
    const Problem p = make_problem(N, M, 4);
    CoupledOtOptions o = small_options();
    o.n_inner = 1000000;
    o.inner_tol = 1e-14;  // inner loops converged: the forward is the fixed-point map
    EXPECT_LT(gradcheck(p, o, grads(p, o, GradMode::Implicit), 1e-6), 1e-8);
    EXPECT_LT(gradcheck(p, o, grads(p, o, GradMode::Unrolled), 1e-6), 1e-5);  // unrolled agrees there too
  }
}

TEST(CoupledGrad, UnrolledConvergesToImplicitAsInnerIterationsGrow) {
  const Problem p = make_problem(8, 7, 5);
  CoupledOtOptions o = small_options();
  double prev = 1e300;
  for (int n_inner : {10, 40, 160, 640, 2560}) {
    o.n_inner = n_inner;
    const auto a = grads(p, o, GradMode::Unrolled), b = grads(p, o, GradMode::Implicit);
    const double scale = b.dCpq.cwiseAbs().maxCoeff() + b.dmu.cwiseAbs().maxCoeff();
    const double diff = std::max({(a.dCpq - b.dCpq).cwiseAbs().maxCoeff(), (a.dCp - b.dCp).cwiseAbs().maxCoeff(),
                                  (a.dCq - b.dCq).cwiseAbs().maxCoeff(), (a.dmu - b.dmu).cwiseAbs().maxCoeff(),
                                  (a.dnu - b.dnu).cwiseAbs().maxCoeff()}) / scale;
    RecordProperty(("rel_diff_n_inner_" + std::to_string(n_inner)).c_str(), std::to_string(diff));
    EXPECT_LT(diff, std::max(prev, 1e-12)) << n_inner;  // monotone until round-off
    prev = diff;
  }
  EXPECT_LT(prev, 1e-8);
}

TEST(CoupledGrad, EnvelopeIsTheLastStepWithItsCentreFixed) {
  // One proximal step (k = 1, constant schedule): the centre G^0 = mu nu^T does not depend on
  // the costs, so the envelope and implicit gradients agree on Cpq, Cp, Cq; they differ on mu
  // (the envelope form drops the centre's dependence on mu).
  const Problem p = make_problem(6, 5, 6);
  CoupledOtOptions o = small_options();
  o.k_start = 1;
  o.outer_count = 1;
  o.schedule = Schedule::Const;
  o.n_inner = 100000;
  o.inner_tol = 1e-14;
  const auto e = grads(p, o, GradMode::Envelope), i = grads(p, o, GradMode::Implicit);
  EXPECT_LT((e.dCpq - i.dCpq).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((e.dCp - i.dCp).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((e.dCq - i.dCq).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_GT((e.dmu - i.dmu).cwiseAbs().maxCoeff(), 1e-6);
  // and with several outer steps it only sees the last one
  o.outer_count = 4;
  const auto e4 = grads(p, o, GradMode::Envelope), i4 = grads(p, o, GradMode::Implicit);
  EXPECT_GT((e4.dCpq - i4.dCpq).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_TRUE(e4.dCpq.allFinite() && e4.dmu.allFinite());
}

TEST(CoupledGrad, ZeroMarginalEntryGivesFiniteGradients) {
  Problem p = make_problem(6, 5, 7);
  p.mu[2] = 0;
  const CoupledOtOptions o = small_options();
  for (GradMode m : {GradMode::Unrolled, GradMode::Implicit, GradMode::Envelope}) {
    const auto g = grads(p, o, m);
    EXPECT_TRUE(g.dCpq.allFinite() && g.dCp.allFinite() && g.dCq.allFinite() && g.dmu.allFinite() &&
                g.dnu.allFinite())
        << to_string(m);
    EXPECT_EQ(g.dCpq.row(2).cwiseAbs().sum(), 0.0);
  }
}

TEST(CoupledGrad, BadCallsThrow) {
  const Problem p = make_problem(4, 3, 8);
  const CoupledOtOptions o = small_options();
  CoupledOtTrace<double> tr;
  const auto r = coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o, &tr);
  EXPECT_THROW(coupled_ot_backward<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o, r, tr, Mat<double>::Ones(3, 4),
                                           Mat<double>(), GradMode::Unrolled),
               Error);
  CoupledOtOptions o2 = o;
  o2.n_outer = 5;  // the trace is from another schedule
  EXPECT_THROW(coupled_ot_backward<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o2, r, tr, p.W, Mat<double>(),
                                           GradMode::Unrolled),
               Error);
}

// checkpoint_every = 0 was divided by before it was validated (SIGFPE): now a clear error.
TEST(CoupledGrad, ZeroCheckpointEveryIsAnErrorNotACrash) {
  const Problem p = make_problem(4, 3, 9);
  const CoupledOtOptions o = small_options();
  CoupledOtTrace<double> tr;
  const auto r = coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o, &tr);
  tr.checkpoint_every = 0;
  std::string msg;
  try {
    coupled_ot_backward<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o, r, tr, p.W, Mat<double>(),
                                GradMode::Unrolled);
  } catch (const Error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("checkpoint_every must be >= 1"), std::string::npos) << msg;
}

// The backward differentiates at the forward's marginals: a mu of the wrong size, or of other
// values, is refused naming it (it used to be ignored: fwd.mu was read instead). With
// normalised marginals a multiple of the forward's mu is the same marginal and is accepted.
TEST(CoupledGrad, MarginalsOtherThanTheForwardsAreRefused) {
  const Problem p = make_problem(5, 4, 10);
  CoupledOtOptions o = small_options();
  auto message = [&](const CoupledOtOptions& oo, const Vec<double>& mu, const Vec<double>& nu) {
    CoupledOtTrace<double> tr;
    const auto r = coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, oo, &tr);
    try {
      coupled_ot_backward<double>(p.Cpq, p.Cp, p.Cq, mu, nu, oo, r, tr, p.W, Mat<double>(),
                                  GradMode::Unrolled);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string short_mu = message(o, p.mu.head(3), p.nu);
  EXPECT_NE(short_mu.find("mu has 3 entries, expected 5"), std::string::npos) << short_mu;
  Vec<double> other_nu = p.nu;
  other_nu[2] += 0.1;
  const std::string other = message(o, p.mu, other_nu);
  EXPECT_NE(other.find("nu is not the forward's marginal (entry 2"), std::string::npos) << other;
  EXPECT_EQ(message(o, p.mu, p.nu), "");
  o.marginals = Marginals::Normalised;
  EXPECT_EQ(message(o, Vec<double>(p.mu * 2.0), p.nu), "");
  EXPECT_NE(message(o, p.mu, other_nu).find("nu is not the forward's marginal"), std::string::npos);
}

TEST(CoupledGrad, OptionsOtherThanTheForwardsAreRefused) {
  const Problem p = make_problem(5, 4, 11);
  const CoupledOtOptions o = small_options();
  CoupledOtTrace<double> tr;
  const auto r = coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, o, &tr);
  auto message = [&](const CoupledOtOptions& oo) {
    try {
      coupled_ot_backward<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, oo, r, tr, p.W, Mat<double>(),
                                  GradMode::Implicit);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message(o), "");
  CoupledOtOptions same = o;  // options that never change the plan
  same.final_h = !o.final_h;
  same.max_workspace_bytes = 1e12;
  EXPECT_EQ(message(same), "");
  struct Change {
    const char* field;
    void (*apply)(CoupledOtOptions&);
  };
  const Change changes[] = {
      {"tau", [](CoupledOtOptions& c) { c.tau *= 2; }},
      {"eps", [](CoupledOtOptions& c) { c.eps *= 2; }},
      {"n_inner", [](CoupledOtOptions& c) { c.n_inner += 1; }},
      {"outer_count", [](CoupledOtOptions& c) { c.outer_count = c.resolved_outer_count() - 1; }},
      {"warm_start", [](CoupledOtOptions& c) { c.warm_start = !c.warm_start; }},
      {"marginals", [](CoupledOtOptions& c) { c.marginals = Marginals::Normalised; }},
      {"h_factor", [](CoupledOtOptions& c) { c.h_factor = 2; }},
  };
  for (const Change& c : changes) {
    CoupledOtOptions other = o;
    c.apply(other);
    const std::string m = message(other);
    EXPECT_NE(m.find(std::string("options.") + c.field + " differs from the forward's"),
              std::string::npos)
        << c.field << ": " << m;
  }
}

}  // namespace
}  // namespace cotreg::ot

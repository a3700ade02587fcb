#include "ot/sinkhorn.h"

#include "common/check.h"
#include "ot/lse.h"
#include "tests/omp_threads.h"

#include <gtest/gtest.h>

#include <random>
#include <string>

namespace cotreg::ot {
namespace {

Mat<double> random_matrix(long n, long m, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  Mat<double> C(n, m);
  for (long t = 0; t < C.size(); ++t) C.data()[t] = U(rng);
  return C;
}
Vec<double> random_weights(long n, unsigned seed, double lo = 0.05, double hi = 1.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(lo, hi);
  Vec<double> v(n);
  for (long i = 0; i < n; ++i) v[i] = U(rng);
  return v;
}

// POT's documented example of ot.unbalanced.sinkhorn_unbalanced (peer-spec 8.3):
// a = b = [.5, .5], M = [[0, 1], [1, 0]], reg = 1, reg_m = 1.
TEST(Sinkhorn, UnbalancedMatchesPotDocstring2x2) {
  Mat<double> M(2, 2);
  M << 0, 1, 1, 0;
  Vec<double> a(2), b(2);
  a << 0.5, 0.5;
  b << 0.5, 0.5;
  SinkhornOptions o;
  o.eps = 1;
  o.tau = 1;
  o.tol = 1e-14;
  o.max_iter = 100000;
  o.reference = Reference::Product;  // reg_type='kl'
  auto r = sinkhorn_log<double>(M, a, b, o);
  EXPECT_NEAR(r.plan(0, 0), 0.3220536, 5e-8);
  EXPECT_NEAR(r.plan(0, 1), 0.1184769, 5e-8);
  EXPECT_NEAR(r.plan(1, 0), 0.1184769, 5e-8);
  EXPECT_NEAR(r.plan(1, 1), 0.3220536, 5e-8);
  o.reference = Reference::Uniform;  // reg_type='entropy'
  r = sinkhorn_log<double>(M, a, b, o);
  EXPECT_NEAR(r.plan(0, 0), 0.5112282, 5e-8);
  EXPECT_NEAR(r.plan(0, 1), 0.1880703, 5e-8);
  EXPECT_TRUE(r.converged);
}

TEST(Sinkhorn, UnbalancedFixedPointAndStationarityAtConvergence) {
  const long N = 40, M = 30;
  const Mat<double> C = random_matrix(N, M, 1);
  const Vec<double> a = random_weights(N, 2), b = random_weights(M, 3);
  for (double eps : {0.1, 0.05, 0.01}) {
    SinkhornOptions o;
    o.eps = eps;
    o.tau = 5;
    o.tol = 1e-13;
    o.max_iter = 200000;
    const auto r = sinkhorn_log<double>(C, a, b, o);
    ASSERT_TRUE(r.converged) << eps;
    EXPECT_LT(r.residual_u, 1e-8);
    EXPECT_LT(r.residual_v, 1e-8);
    // first-order optimality: C + eps log(G / (a b^T)) + tau log(r / a) (+) tau log(c / b) = 0
    const Vec<double> rs = r.plan.rowwise().sum(), cs = r.plan.colwise().sum().transpose();
    double worst = 0;
    for (long i = 0; i < N; ++i)
      for (long j = 0; j < M; ++j)
        worst = std::max(worst, std::abs(C(i, j) + eps * (r.log_plan(i, j) - std::log(a[i] * b[j])) +
                                         o.tau * std::log(rs[i] / a[i]) + o.tau * std::log(cs[j] / b[j])));
    EXPECT_LT(worst, 1e-9) << eps;
  }
}

TEST(Sinkhorn, BalancedMarginalsMatch) {
  const Mat<double> C = random_matrix(25, 20, 4);
  Vec<double> a = random_weights(25, 5), b = random_weights(20, 6);
  a /= a.sum();
  b /= b.sum();
  SinkhornOptions o;
  o.eps = 0.01;
  o.tol = 1e-13;
  o.max_iter = 100000;
  const auto r = sinkhorn_log<double>(C, a, b, o);
  EXPECT_TRUE(r.converged);
  EXPECT_LT(r.row_l1, 1e-10);
  EXPECT_LT(r.col_l1, 1e-10);
}

TEST(Sinkhorn, LargeTauGivesTheBalancedPlan) {
  const Mat<double> C = random_matrix(15, 12, 7);
  Vec<double> a = random_weights(15, 8), b = random_weights(12, 9);
  a /= a.sum();
  b /= b.sum();
  SinkhornOptions o;
  o.eps = 0.05;
  o.tol = 1e-10;
  o.max_iter = 20000;
  const auto bal = sinkhorn_log<double>(C, a, b, o);
  double prev = 1e300;
  for (double tau : {1.0, 1e2, 1e4, 1e6}) {
    o.tau = tau;
    const auto un = sinkhorn_log<double>(C, a, b, o);
    const double d = (un.plan - bal.plan).cwiseAbs().maxCoeff();
    EXPECT_LT(d, prev) << tau;  // monotone approach
    prev = d;
    if (tau == 1e6) {
      EXPECT_LT(d, 1e-6);
      EXPECT_LT(un.row_l1, 1e-6);
      EXPECT_LT(un.col_l1, 1e-6);
    }
  }
}

TEST(Sinkhorn, ZeroMarginalEntryGivesAnEmptyRowNotNaN) {
  const Mat<double> C = random_matrix(6, 5, 10);
  Vec<double> a = random_weights(6, 11), b = random_weights(5, 12);
  a[2] = 0;
  SinkhornOptions o;
  o.eps = 0.001;
  o.tau = 5;
  const auto r = sinkhorn_log<double>(C, a, b, o);
  EXPECT_TRUE(r.plan.allFinite());
  EXPECT_EQ(r.plan.row(2).cwiseAbs().sum(), 0.0);
  EXPECT_TRUE(std::isinf(r.log_u[2]));
}

TEST(Sinkhorn, BadInputThrows) {
  const Mat<double> C = random_matrix(4, 3, 13);
  const Vec<double> a = random_weights(4, 14), b = random_weights(3, 15);
  SinkhornOptions o;
  Mat<double> bad = C;
  bad(1, 1) = NAN;
  EXPECT_THROW(sinkhorn_log<double>(bad, a, b, o), Error);
  bad(1, 1) = INFINITY;
  EXPECT_THROW(sinkhorn_log<double>(bad, a, b, o), Error);
  Vec<double> an = a;
  an[0] = -0.1;
  EXPECT_THROW(sinkhorn_log<double>(C, an, b, o), Error);
  EXPECT_THROW(sinkhorn_log<double>(C, Vec<double>::Zero(4), b, o), Error);
  EXPECT_THROW(sinkhorn_log<double>(C, b, a, o), Error);  // shapes
  o.eps = 0;
  EXPECT_THROW(sinkhorn_log<double>(C, a, b, o), Error);
  o.eps = 0.1;
  o.max_iter = 0;
  EXPECT_THROW(sinkhorn_log<double>(C, a, b, o), Error);
  o.max_iter = 10;
  o.tol = -1e-9;
  EXPECT_THROW(sinkhorn_log<double>(C, a, b, o), Error);
}

TEST(Sinkhorn, ConvergedOnlyWhenTheLastIterationMovedLessThanTol) {
  const Mat<double> C = random_matrix(12, 9, 31);
  const Vec<double> a = random_weights(12, 32), b = random_weights(9, 33);
  SinkhornOptions o;
  o.eps = 0.05;
  o.tau = 5;
  o.tol = 1e-12;
  o.max_iter = 3;  // far from 1e-12
  const auto cut = sinkhorn_log<double>(C, a, b, o);
  EXPECT_EQ(cut.iterations, 3);
  EXPECT_GT(cut.last_change, 1e-6);
  EXPECT_FALSE(cut.converged);
  // The residuals: what the next u half-step and then the v half-step from the returned pair
  // would change (each from the returned potentials, not a chained iteration).
  const double rho = o.tau / (o.tau + o.eps);
  const Vec<double> log_a = a.array().log().matrix(), log_b = b.array().log().matrix();
  const Mat<double> log_K = ((-C / o.eps).colwise() + log_a).rowwise() + log_b.transpose();
  Vec<double> lse, next;
  lse_rows(log_K, cut.log_v, lse);
  half_step(log_a, lse, rho, next);
  EXPECT_NEAR(cut.residual_u, max_change(next, cut.log_u), 1e-12);
  lse_cols(log_K, cut.log_u, lse);
  half_step(log_b, lse, rho, next);
  EXPECT_NEAR(cut.residual_v, max_change(next, cut.log_v), 1e-12);  // ~0: v was the last half-step
  EXPECT_GT(cut.residual_u, 1e-6);
  o.max_iter = 100000;
  const auto full = sinkhorn_log<double>(C, a, b, o);
  EXPECT_LT(full.iterations, o.max_iter);
  EXPECT_LT(full.last_change, o.tol);
  EXPECT_TRUE(full.converged);
}

TEST(Sinkhorn, LastChangeIsTheLargerOfTheTwoPotentialsChanges) {
  // A warm start whose u is already the u half-step of its v: the iteration changes u by
  // rounding only and v by a lot. The reported change must be v's (the plain half-steps here).
  const long N = 10, M = 8;
  const Mat<double> C = random_matrix(N, M, 34);
  const Vec<double> a = random_weights(N, 35), b = random_weights(M, 36);
  const double eps = 0.2, tau = 5, rho = tau / (tau + eps);
  const Vec<double> log_a = a.array().log().matrix(), log_b = b.array().log().matrix();
  const Mat<double> log_K = ((-C / eps).colwise() + log_a).rowwise() + log_b.transpose();
  const Vec<double> v0 = Vec<double>::LinSpaced(M, -3, 3);
  Vec<double> lse, u0, nv;
  lse_rows(log_K, v0, lse);
  half_step(log_a, lse, rho, u0);
  lse_cols(log_K, u0, lse);
  half_step(log_b, lse, rho, nv);
  const double dv = max_change(nv, v0);
  ASSERT_GT(dv, 0.5);  // the case this test is about
  Vec<double> u = u0, v = v0;
  double change = 0;
  ASSERT_EQ(sinkhorn_iterate<double>(log_K, log_a, log_b, rho, 1, 0.0, u, v, &change), 1);
  EXPECT_LT(max_change(u, u0), 1e-12);
  EXPECT_LT(max_change(v, nv), 1e-12);
  EXPECT_NEAR(change, dv, 1e-12);
}

TEST(Sinkhorn, EmptySetGivesEmptyPlan) {
  const auto r = sinkhorn_log<double>(Mat<double>(0, 3), Vec<double>(0), Vec<double>::Ones(3), SinkhornOptions{});
  EXPECT_EQ(r.plan.rows(), 0);
  EXPECT_EQ(r.plan.cols(), 3);
}

TEST(Sinkhorn, FusedDensePathIsThreadIndependentAndAtTheFixedPoint) {
  // 760 x 700 = 532 000 entries (above kFusedParallelMin = 2^19: 16 row chunks, threaded) at
  // eps 0.05: dense kernel, the fused one-pass sweep.
  const long N = 760, M = 700;
  const Mat<double> C = random_matrix(N, M, 7);
  const Vec<double> a = random_weights(N, 8), b = random_weights(M, 9);
  SinkhornOptions o;
  o.eps = 0.05;
  o.tau = 5;
  o.tol = 1e-12;
  o.max_iter = 100000;
  std::vector<SinkhornResult<double>> rs;
  for (int threads : {1, 2}) {
    test::OmpThreads scope(threads);
    rs.push_back(sinkhorn_log<double>(C, a, b, o));
  }
  EXPECT_EQ(rs[0].iterations, rs[1].iterations);
  EXPECT_EQ(rs[0].log_u, rs[1].log_u);
  EXPECT_EQ(rs[0].log_v, rs[1].log_v);
  ASSERT_TRUE(rs[0].converged);
  EXPECT_LT(rs[0].residual_u, 1e-9);  // dense lse_rows / lse_cols check of the fused iterate
  EXPECT_LT(rs[0].residual_v, 1e-9);
}

TEST(Sinkhorn, FusedDenseIteratesMatchTheNaiveLogDomainIterates) {
  // The fused sweep (blocks of rows, absorbed kernel, vector log / exp) against the plain
  // log-domain half-steps (dense lse_rows / lse_cols), iterate for iterate, before convergence.
  // 250 x 190: one chunk (below 2^19 entries), blocks of 16 rows (fused_block_rows(190)), the last
  // of 10. With a zero entry in each marginal (an empty row and column: the per-row checks),
  // without (no empty row: the vector checks of whole blocks), without but with one row 9
  // further from every column (at eps 0.01 its kernel row underflows: it is absorbed
  // row-normalised), and with one column 9 further instead (its column sum underflows: the sweep
  // must see the zero sum and hand over to the screened path). With costs shifted by 2.5 at eps
  // 0.01 the first u half-step moves the potentials by ~250, beyond the absorption range (200 in
  // double): the drifted second pass (re-absorb, then the v half-step alone) runs as well.
  // 730 x 719 (above 2^19 entries): 16 chunks of 45-46 rows (5 blocks of 8, one short) merged in
  // order, at 7 iterations only. M = 190 and 719 leave 6 and 7 entries after the last line of 8.
  // 530 x 1000: blocks of 4 rows (fused_block_rows(1000): 4 rows fill 32 KB), the vector log /
  // exp padded to 8 lanes, 16 chunks of 33-34 rows (the last block of 1 or 2 rows).
  for (const auto& [N, M] : {std::pair{250L, 190L}, std::pair{730L, 719L}, std::pair{530L, 1000L}})
  for (const int kind : {0, 1, 2, 3}) {
    const bool empty = kind == 0;
    Mat<double> C = random_matrix(N, M, 21);
    Vec<double> a = random_weights(N, 22), b = random_weights(M, 23);
    if (empty) a[17] = b[40] = 0;
    if (kind == 2) C.row(33).array() += 9;
    if (kind == 3) C.col(77).array() += 9;
    const double tau = 5;
    for (const auto& [eps, shift] : {std::pair{0.05, 0.0}, std::pair{0.01, 0.0}, std::pair{0.01, 2.5}}) {
      const double rho = tau / (tau + eps);
      const Vec<double> log_a = a.array().log().matrix(), log_b = b.array().log().matrix();
      const Mat<double> log_K = ((-(C.array() + shift).matrix() / eps).colwise() + log_a).rowwise() + log_b.transpose();
      for (int iters : {1, 7, 40}) {
        if (N > 250 && iters != 7) continue;
        Vec<double> fu, fv;
        double change = 0;
        ASSERT_EQ(sinkhorn_iterate<double>(log_K, log_a, log_b, rho, iters, 0.0, fu, fv, &change), iters);
        Vec<double> nu = Vec<double>::Zero(N), nv = Vec<double>::Zero(M), lse;
        for (int it = 0; it < iters; ++it) {
          lse_rows(log_K, nv, lse);
          half_step(log_a, lse, rho, nu);
          lse_cols(log_K, nu, lse);
          half_step(log_b, lse, rho, nv);
        }
        EXPECT_EQ(fu[17] == neg_inf<double>(), empty);
        EXPECT_EQ(fv[40] == neg_inf<double>(), empty);
        // Potentials of size up to ~1000 at eps 0.01: 1e-9 absolute is ~1e-12 relative.
        const std::string what = "eps " + std::to_string(eps) + ", shift " + std::to_string(shift) + ", " +
                                 std::to_string(iters) + " iterations, " + (empty ? "an empty row" : kind == 1 ? "no empty row" : kind == 2 ? "a far row" : "a far column");
        EXPECT_LT(max_change(fu, nu), 1e-9) << what;
        EXPECT_LT(max_change(fv, nv), 1e-9) << what;
        EXPECT_GT(nu.cwiseAbs().redux([](double x, double y) { return std::isinf(x) ? y : std::isinf(y) ? x : std::max(x, y); }), 1.0);
      }
    }
  }
}

TEST(Sinkhorn, FusedDenseIteratesInFloatMatchTheDoubleIterates) {
  // The float sweep (blocks of 32 rows, 16 lanes) on the same problem cast to float, against
  // the double naive half-steps: 250 x 190, a last block of 26 rows, 14 entries after the last
  // full line of 16.
  // Measured: within 1.3e-6 (eps 0.05) and 7.9e-7 (0.01) of the double potentials after 7
  // iterations; float rounds each kernel term to ~6e-8 relative. The bound is 2e-5; one row
  // left out of the column sums moves the v potentials by ~1/250 = 4e-3.
  const long N = 250, M = 190;
  const Mat<double> C = random_matrix(N, M, 31);
  const Vec<double> a = random_weights(N, 32), b = random_weights(M, 33);
  const double tau = 5;
  for (const double eps : {0.05, 0.01}) {
    const double rho = tau / (tau + eps);
    const Vec<double> log_a = a.array().log().matrix(), log_b = b.array().log().matrix();
    const Mat<double> log_K = ((-C / eps).colwise() + log_a).rowwise() + log_b.transpose();
    Vec<float> fu, fv;
    float change = 0;
    ASSERT_EQ(sinkhorn_iterate<float>(log_K.cast<float>(), log_a.cast<float>(), log_b.cast<float>(), float(rho), 7,
                                      0.f, fu, fv, &change), 7);
    Vec<double> nu = Vec<double>::Zero(N), nv = Vec<double>::Zero(M), lse;
    for (int it = 0; it < 7; ++it) {
      lse_rows(log_K, nv, lse);
      half_step(log_a, lse, rho, nu);
      lse_cols(log_K, nu, lse);
      half_step(log_b, lse, rho, nv);
    }
    EXPECT_LT(max_change(fu.cast<double>().eval(), nu), 2e-5) << "eps " << eps;
    EXPECT_LT(max_change(fv.cast<double>().eval(), nv), 2e-5) << "eps " << eps;
    EXPECT_GT(nu.cwiseAbs().maxCoeff(), 0.5);
  }
}

// iters u+v iterations of the plain log-domain half-steps (dense lse_rows / lse_cols) from 0.
template <typename T>
void naive_iterates(const Mat<T>& log_K, const Vec<T>& log_a, const Vec<T>& log_b, T rho, int iters,
                    Vec<T>& nu, Vec<T>& nv) {
  nu = Vec<T>::Zero(log_K.rows());
  nv = Vec<T>::Zero(log_K.cols());
  Vec<T> lse;
  for (int it = 0; it < iters; ++it) {
    lse_rows(log_K, nv, lse);
    half_step(log_a, lse, rho, nu);
    lse_cols(log_K, nu, lse);
    half_step(log_b, lse, rho, nv);
  }
}

// sinkhorn_iterate (the fused sweep on dense kernels) against naive_iterates, both in T, after
// `iters` iterations: max |fused - naive| of u and of v, and the potentials (as double).
struct FusedVsNaive {
  double du = 0, dv = 0;
  Vec<double> fv, nu, nv;
};
template <typename T>
FusedVsNaive fused_vs_naive(const Mat<double>& log_K, const Vec<double>& log_a,
                            const Vec<double>& log_b, double rho, int iters) {
  const Mat<T> K = log_K.cast<T>();
  const Vec<T> la = log_a.cast<T>(), lb = log_b.cast<T>();
  Vec<T> fu, fv, nu, nv;
  EXPECT_EQ(sinkhorn_iterate<T>(K, la, lb, T(rho), iters, T(0), fu, fv, nullptr), iters);
  naive_iterates<T>(K, la, lb, T(rho), iters, nu, nv);
  FusedVsNaive r;
  r.du = max_change(fu, nu);
  r.dv = max_change(fv, nv);
  r.fv = fv.template cast<double>();
  r.nu = nu.template cast<double>();
  r.nv = nv.template cast<double>();
  return r;
}

// The 100 x 90 problem of the two underflow tests: eps 0.01, tau 5, U uniform, weights ~1/N, 1/M.
struct UnderflowProblem {
  long N = 100, M = 90;
  double eps = 0.01, rho = 5 / (5 + 0.01);
  Mat<double> U = random_matrix(100, 90, 41);
  Vec<double> a = random_weights(100, 42, 0.5, 1.5) / 100.0,
              b = random_weights(90, 43, 0.5, 1.5) / 90.0;
};

TEST(Sinkhorn, FusedPathMatchesTheNaiveIteratesWhenTheKernelNearsUnderflow) {
  // log_K = -(off + 0.5 U) / eps at eps 0.01 (plain entropy): every row's largest entry just above
  // exp's flush point (-708 in double, -87 in float), where the fused sweep's kernel, absorbed with
  // the starting potentials (0), keeps only a row's largest few terms. The first u half-step then
  // came from a truncated sum. Measured before the fix, against the naive half-steps in the same
  // precision: max |log_u - naive| 2.2e-3 after 1 iteration and 2.6e-4 after 100 (double, off 7),
  // 5.8e-3 and 7.7e-4 in float (off 0.8); 0.13 after 1 with only rows 0-9 shifted (both).
  // Rows whose largest kernel term is that small are now absorbed row-normalised (largest term
  // 1). In double the sweep must match the naive iterates as for ordinary costs (1e-9 absolute on
  // potentials of ~700, as FusedDenseIteratesMatchTheNaiveLogDomainIterates); in float the float
  // naive iterates to 2e-5 (measured after: 7.6e-6, 1 ulp of the potentials of ~80). off 6
  // (largest -600, exact before too) as a control.
  const UnderflowProblem P;
  const long N = P.N;
  const double eps = P.eps, rho = P.rho;
  const Mat<double>& U = P.U;
  const Vec<double>&a = P.a, &b = P.b;
  const Vec<double> log_a = a.array().log().matrix(), log_b = b.array().log().matrix();
  struct Case {
    double off;
    long rows;  // rows shifted by off (the others by 0)
    bool in_float;
  };
  for (const Case& c : {Case{7.0, N, false}, Case{6.0, N, false}, Case{7.05, 10, false},
                        Case{0.8, N, true}, Case{0.84, 10, true}}) {
    Mat<double> C = 0.5 * U;
    C.topRows(c.rows).array() += c.off;
    const Mat<double> log_K = -C / eps;
    for (int iters : {1, 10, 100}) {
      const std::string what = "off " + std::to_string(c.off) + " on " + std::to_string(c.rows) +
                               " rows, " + (c.in_float ? "float, " : "double, ") +
                               std::to_string(iters) + " iterations";
      const FusedVsNaive r = c.in_float ? fused_vs_naive<float>(log_K, log_a, log_b, rho, iters)
                                        : fused_vs_naive<double>(log_K, log_a, log_b, rho, iters);
      EXPECT_GT(r.nu.cwiseAbs().maxCoeff(), c.in_float ? 50.0 : 400.0)
          << what;  // the far rows' potentials
      EXPECT_LT(r.du, c.in_float ? 2e-5 : 1e-9) << what;
      EXPECT_LT(r.dv, c.in_float ? 2e-5 : 1e-9) << what;
    }
  }
  // Ordinary costs shifted by 2.5 (the first u half-step drifts past the absorption range: the
  // kernel is re-absorbed with the new u, then the v half-step alone) and two source weights of
  // 1e-300 and 1e-305: those rows of the re-absorbed kernel carry their mass, below the floor, so
  // they are row-normalised and weighted by exp(u - alpha) in the column sums. Before the fix:
  // 5.5e-4 from the second iteration on.
  Vec<double> a2 = a;
  a2[5] = 1e-300;
  a2[6] = 1e-305;
  const Vec<double> log_a2 = a2.array().log().matrix();
  const Mat<double> log_K = -(U.array() + 2.5).matrix() / eps;
  for (int iters : {1, 2, 10, 100}) {
    const FusedVsNaive r = fused_vs_naive<double>(log_K, log_a2, log_b, rho, iters);
    EXPECT_LT(r.du, 1e-9) << "tiny weights, " << iters << " iterations";
    EXPECT_LT(r.dv, 1e-9) << "tiny weights, " << iters << " iterations";
  }
}

TEST(Sinkhorn, FusedPathMatchesTheNaiveIteratesWhenAColumnSumNearsUnderflow) {
  // The column counterpart of the test above: C = 0.5 U at eps 0.01 (plain entropy) with the first
  // `cols` columns off further from every source, so that their kernel columns, absorbed with
  // the starting potentials, keep only their largest few terms above exp's flush point, and the
  // first v half-step summed what was left. Measured before the fix against long double iterates
  // (max |log_v - naive| after 1 iteration): 3.0e-3 for 1 column off 7 in double, 0.53 for 5
  // off 7.05, 0.79 with costs shifted by 2.5 (the drifted pass), 2.9 for 5 columns off 0.84 in
  // float; 1.2e-4 to 0.12 from the 2nd iteration on for two target weights of 1e-300 and 1e-305
  // (their columns carry their mass, below the floor). Column sums that small are now redone from
  // log_K (fused_tiny_columns). Also with an empty row and column (the per-column checks), and
  // with one source 1 further from every ordinary target and 7.1 from the far column: its weight
  // in the first column sums is e^95 while its kernel entry there flushed, so the floor must
  // count the weights (the sum of the other rows' terms, e^-655, is above 4 N min / epsilon).
  // Bounds as above: 1e-9 in double, 2e-5 in float; off 6 (largest -600, exact before too) as
  // a control.
  const UnderflowProblem P;
  const double eps = P.eps, rho = P.rho;
  const Mat<double>& U = P.U;
  const Vec<double>&a = P.a, &b = P.b;
  struct Case {
    const char* what;
    double off;
    long cols;     // columns shifted by off
    double shift;  // all costs
    bool in_float;
    int special;  // 1: tiny target weights, 2: an empty row and column, 3: an outlier source
  };
  for (const Case& c :
       {Case{"1 far column", 7.0, 1, 0, false, 0}, Case{"5 far columns", 7.05, 5, 0, false, 0},
        Case{"control", 6.0, 5, 0, false, 0}, Case{"drifted", 7.0, 3, 2.5, false, 0},
        Case{"tiny weights", 0, 0, 2.5, false, 1}, Case{"empty row", 7.0, 3, 0, false, 2},
        Case{"outlier source", 6.5, 1, 0, false, 3}, Case{"float, 1", 0.8, 1, 0, true, 0},
        Case{"float, 5", 0.84, 5, 0, true, 0}}) {
    Mat<double> C = 0.5 * U;
    C.array() += c.shift;
    C.leftCols(c.cols).array() += c.off;
    Vec<double> a2 = a, b2 = b;
    if (c.special == 1) b2[3] = 1e-300, b2[4] = 1e-305;
    if (c.special == 2) a2[17] = b2[40] = 0;
    if (c.special == 3) {
      C.row(7).array() += 1.0;
      C(7, 0) = 7.1;
    }
    const Mat<double> log_K = -C / eps;
    const Vec<double> log_a = a2.array().log().matrix(), log_b = b2.array().log().matrix();
    for (int iters : {1, 2, 10, 100}) {
      const std::string what = std::string(c.what) + ", " + std::to_string(iters) + " iterations";
      const FusedVsNaive r = c.in_float ? fused_vs_naive<float>(log_K, log_a, log_b, rho, iters)
                                        : fused_vs_naive<double>(log_K, log_a, log_b, rho, iters);
      const double vmax = r.nv.head(std::max(c.cols, 1L)).cwiseAbs().maxCoeff();
      if (c.special == 2) {
        EXPECT_EQ(r.fv[40], neg_inf<double>()) << what;
      }
      if (c.cols > 0) {
        EXPECT_GT(vmax, c.in_float ? 50.0 : 400.0) << what;  // the far columns' potentials
      }
      EXPECT_LT(r.du, c.in_float ? 2e-5 : 1e-9) << what;
      EXPECT_LT(r.dv, c.in_float ? 2e-5 : 1e-9) << what;
    }
  }
}

// Costs in [0, 1] at eps 1e-17: the potentials reach 1e17 and log G = log_u + log_v + log_K
// cancels (the plan had row_l1 2.1 while "converged" with residuals 0). sinkhorn_log has no
// status: it throws, naming eps, the bound and the type.
TEST(Sinkhorn, TinyEpsThrowsPrecisionLoss) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(0, 1);
  Mat<double> C(5, 4);
  for (long t = 0; t < C.size(); ++t) C.data()[t] = U(rng);
  const Vec<double> a = Vec<double>::Constant(5, 0.5), b = Vec<double>::Constant(4, 2.5 / 4);
  SinkhornOptions o;
  o.eps = 1e-17;
  std::string msg;
  try {
    sinkhorn_log<double>(C, a, b, o);
  } catch (const Error& e) {
    msg = e.what();
  }
  for (const char* part : {"sinkhorn_log: precision lost at eps = 1e-17", "double",
                           "raise eps or scale the costs down"})
    EXPECT_NE(msg.find(part), std::string::npos) << part << " in " << msg;
  o.eps = 1e-2;
  EXPECT_NO_THROW(sinkhorn_log<double>(C, a, b, o));
}

// eps = 1e-40 becomes a subnormal float: the kernel -C / eps overflows and the plan was NaN with
// converged = true. Refused up front, naming eps and the type.
TEST(Sinkhorn, EpsThatIsNotANormalFloatIsRefused) {
  const Mat<float> C = Mat<float>::Constant(3, 2, 0.5f);
  const Vec<float> a = Vec<float>::Constant(3, 0.5f), b = Vec<float>::Constant(2, 0.75f);
  SinkhornOptions o;
  o.eps = 1e-40;
  std::string msg;
  try {
    sinkhorn_log<float>(C, a, b, o);
  } catch (const Error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("sinkhorn_log: eps = 1e-40 is not a normal positive float"), std::string::npos)
      << msg;
}

}  // namespace
}  // namespace cotreg::ot

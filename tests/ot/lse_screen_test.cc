#include "ot/lse_screen.h"

#include "common/check.h"
#include "ot/lse.h"
#include "tests/omp_threads.h"

#include <gtest/gtest.h>

#include <random>

namespace cotreg::ot {
namespace {

// A = -C / eps for C uniform in [0, 1] (203 x 29: the rows-mode chunks of 12-13 rows and the
// columns of 29 both run the 8-wide mask scans and their scalar tails), with one
// empty row (all -inf), as log_K has for a zero marginal entry.
Mat<double> log_kernel(double eps, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  Mat<double> A(203, 29);
  for (long t = 0; t < A.size(); ++t) A.data()[t] = -U(rng) / eps;
  A.row(5).setConstant(neg_inf<double>());
  return A;
}

// A random walk of potentials with steps up to `step` (drifts past kScreenSlack and
// absorb_drift, so the lists are rebuilt and the dense kernel re-absorbed along the way).
std::vector<Vec<double>> walk(long n, int count, double step, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-step, step);
  std::vector<Vec<double>> out;
  Vec<double> a = Vec<double>::Zero(n);
  for (int t = 0; t < count; ++t) {
    for (long i = 0; i < n; ++i) a[i] += U(rng);
    out.push_back(a);
  }
  return out;
}

TEST(ScreenedLse, RowsModeGivesTheBitsOfColumnsModeOnTheTranspose) {
  // eps 0.001: entries spread over 1000 units, sparse lists; eps 0.5: every entry a candidate,
  // the dense (absorbed kernel) mode.
  for (const double eps : {0.001, 0.5}) {
    const Mat<double> A = log_kernel(eps, 7);
    const Mat<double> At = A.transpose();
    ScreenedLse<double> cols, rows;
    screened_lse_reset(cols, At);
    screened_lse_reset_rows(rows, A);
    for (const Vec<double>& a : walk(A.cols(), 40, eps < 0.01 ? 40.0 : 60.0, 11)) {
      Vec<double> oc, orow, exact;
      screened_lse(cols, a, oc);
      screened_lse(rows, a, orow);
      ASSERT_EQ(orow.size(), A.rows());
      for (long i = 0; i < A.rows(); ++i) EXPECT_EQ(orow[i], oc[i]) << "eps " << eps << " row " << i;
      lse_rows(A, a, exact);  // the dense reference: equal to ulps (left-out terms are < e^-50)
      EXPECT_EQ(orow[5], neg_inf<double>());
      for (long i = 0; i < A.rows(); ++i)
        if (i != 5) {
          EXPECT_NEAR(orow[i], exact[i], 1e-12 * std::max(1.0, std::abs(exact[i]))) << "eps " << eps;
        }
    }
    EXPECT_EQ(rows.dense, eps > 0.01);
    EXPECT_GT(rows.rebuilds + rows.absorptions, 2);  // the walk did move the lists / the kernel
  }
}

TEST(ScreenedLse, DenseQueryBuildsTheListsOnlyAndTheNextCallSumsAsUsual) {
  // screened_lse_dense tells the two modes apart without absorbing or summing; the call after it
  // gives the bits of a fresh ScreenedLse's first call (the lists it built are the same).
  for (const double eps : {0.001, 0.5}) {
    const Mat<double> A = log_kernel(eps, 9);
    const Vec<double> a = walk(A.rows(), 1, 5.0, 13).front();
    ScreenedLse<double> q, fresh;
    screened_lse_reset(q, A);
    screened_lse_reset(fresh, A);
    EXPECT_EQ(screened_lse_dense(q, a), eps > 0.01) << "eps " << eps;
    EXPECT_EQ(q.absorptions, 0);
    EXPECT_EQ(q.calls, 0);
    Vec<double> oq, of;
    screened_lse(q, a, oq);
    screened_lse(fresh, a, of);
    ASSERT_EQ(oq.size(), of.size());
    for (long c = 0; c < oq.size(); ++c) EXPECT_EQ(oq[c], of[c]) << "eps " << eps << " column " << c;
    EXPECT_EQ(q.rebuilds, fresh.rebuilds);
  }
  const Mat<double> A = log_kernel(0.5, 9);  // screened_lse_reset keeps a pointer to it
  ScreenedLse<double> s;
  screened_lse_reset(s, A);
  EXPECT_THROW(screened_lse_dense(s, Vec<double>(Vec<double>::Zero(3))), Error);  // wrong length
}

TEST(ScreenedLse, FewCandidateColumnsMatchTheDenseLseForAnyThreadCount) {
  // The list mode's usual case late in a solve: columns with a handful of candidates, whose exps
  // and logs run batched over all such columns of a thread's range. 256 x 6000: column c has
  // c % 9 entries in [-3, 0] and every other entry in [-2e4, -1e4] (about 6 of those within
  // reach of the maximum where c % 9 = 0), column 1 is all -inf (no candidate) and row 5 is
  // -inf (an empty row). Enough entries that the sums run threaded (kLseParallelMin); 1 and
  // 2 threads must give the same bits, and both the dense LSE to ~1e-13.
  const long R = 256, C = 6000;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(0, 1);
  Mat<double> A(R, C);
  for (long c = 0; c < C; ++c) {
    for (long r = 0; r < R; ++r) A(r, c) = -1e4 * (1 + U(rng));
    for (long t = 0; t < c % 9; ++t) A((c * 7 + t * 31) % R, c) = -3 * U(rng);
  }
  A.col(1).setConstant(neg_inf<double>());
  A.row(5).setConstant(neg_inf<double>());
  const std::vector<Vec<double>> as = walk(R, 4, 1.0, 17);  // drifts < kScreenSlack: no rebuild
  std::vector<std::vector<Vec<double>>> outs;
  for (const int threads : {1, 2}) {
    test::OmpThreads scope(threads);
    ScreenedLse<double> s;
    screened_lse_reset(s, A);
    outs.emplace_back();
    for (const Vec<double>& a : as) {
      outs.back().emplace_back();
      screened_lse(s, a, outs.back().back());
    }
    ASSERT_FALSE(s.dense);
    EXPECT_EQ(s.rebuilds, 1);
    EXPECT_GE(s.ptr[C] + C, kLseParallelMin);  // the threaded branch
    long few = 0, one = 0;
    for (long c = 0; c < C; ++c) {
      const long n = s.ptr[c + 1] - s.ptr[c];
      few += n >= 2 && n <= 8;
      one += n == 1;
    }
    EXPECT_GT(few, 3000);
    EXPECT_GT(one, 300);
    EXPECT_EQ(s.ptr[2] - s.ptr[1], 0);
  }
  for (size_t k = 0; k < as.size(); ++k) {
    Vec<double> exact;
    lse_cols(A, as[k], exact);
    EXPECT_EQ(outs[0][k], outs[1][k]) << "call " << k;
    EXPECT_EQ(outs[0][k][1], neg_inf<double>());
    for (long c = 0; c < C; ++c)
      if (c != 1) {
        ASSERT_NEAR(outs[0][k][c], exact[c], 1e-13 * std::max(1.0, std::abs(exact[c]))) << "call " << k << " column " << c;
      }
  }
}

// The lists must hold every row that can reach the column maximum before the next rebuild: a row
// 131 below the maximum (inside drop + 2 slack = 210) that rises by 79 while the maximum's row
// falls by 79 (a drift of 79 < kScreenSlack: no rebuild) ends up 27 above it. Columns and rows
// mode.
TEST(ScreenedLse, ARowThatOvertakesTheMaximumWithinTheSlackIsInTheLists) {
  const long R = 16, C = 4;
  Mat<double> A = Mat<double>::Constant(R, C, -1000.0);
  A.row(0).setZero();
  A.row(1).setConstant(-131.0);
  Vec<double> a0 = Vec<double>::Zero(R), a1 = Vec<double>::Zero(R);
  a1[0] = -79.0;
  a1[1] = 79.0;
  const Mat<double> At = A.transpose();
  for (const bool rows : {false, true}) {
    ScreenedLse<double> s;
    if (rows)
      screened_lse_reset_rows(s, At);
    else
      screened_lse_reset(s, A);
    Vec<double> out, exact;
    screened_lse(s, a0, out);
    ASSERT_FALSE(s.dense);
    screened_lse(s, a1, out);
    EXPECT_EQ(s.rebuilds, 1) << "rows " << rows;
    lse_cols(A, a1, exact);  // -52 + log(1 + e^-27)
    ASSERT_EQ(out.size(), C);
    for (long c = 0; c < C; ++c)
      EXPECT_NEAR(out[c], exact[c], 1e-12 * std::abs(exact[c])) << "rows " << rows;
    EXPECT_NEAR(exact[0], -52.0 + std::log1p(std::exp(-27.0)), 1e-12);
  }
}

TEST(ScreenedLse, RejectsAVectorOfTheWrongLength) {
  const Mat<double> A = log_kernel(0.001, 3);
  ScreenedLse<double> s;
  screened_lse_reset(s, A);
  Vec<double> out;
  EXPECT_THROW(screened_lse(s, Vec<double>(Vec<double>::Zero(A.rows() + 1)), out), Error);
  screened_lse_reset_rows(s, A);
  EXPECT_THROW(screened_lse(s, Vec<double>(Vec<double>::Zero(A.rows())), out),
               Error);  // rows mode reduces over the columns
}

}  // namespace
}  // namespace cotreg::ot

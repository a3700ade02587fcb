#include "ot/gw.h"

#include "common/check.h"

#include <gtest/gtest.h>

#include <random>

namespace cotreg::ot {
namespace {

Mat<double> rnd(long n, long m, std::mt19937& rng) {
  std::uniform_real_distribution<double> U(0, 1);
  Mat<double> X(n, m);
  for (long t = 0; t < X.size(); ++t) X.data()[t] = U(rng);
  return X;
}

// The literal O(N^2 M^2) definition H_kl = sum_ij (Cp_ik - Cq_jl)^2 G_ij.
Mat<double> gw_h_bruteforce(const Mat<double>& Cp, const Mat<double>& Cq, const Mat<double>& G) {
  Mat<double> H = Mat<double>::Zero(G.rows(), G.cols());
  for (long k = 0; k < G.rows(); ++k)
    for (long l = 0; l < G.cols(); ++l)
      for (long i = 0; i < G.rows(); ++i)
        for (long j = 0; j < G.cols(); ++j) H(k, l) += (Cp(i, k) - Cq(j, l)) * (Cp(i, k) - Cq(j, l)) * G(i, j);
  return H;
}

TEST(GwH, DecompositionMatchesBruteForce) {
  std::mt19937 rng(3);
  for (int rep = 0; rep < 4; ++rep) {
    Mat<double> Cp = rnd(10, 10, rng), Cq = rnd(12, 12, rng);
    if (rep % 2 == 0) {  // symmetric and asymmetric cases
      Cp = (Cp + Cp.transpose()).eval();
      Cq = (Cq + Cq.transpose()).eval();
    }
    const Mat<double> G = rnd(10, 12, rng) * 3.0;  // unbalanced: marginals are G's own
    const Mat<double> H = gw_h<double>(Cp, Cq, G), Hb = gw_h_bruteforce(Cp, Cq, G);
    EXPECT_LE((H - Hb).cwiseAbs().maxCoeff(), 1e-12 * Hb.cwiseAbs().maxCoeff()) << rep;
    const Mat<float> Hf = gw_h<float>(Cp.cast<float>(), Cq.cast<float>(), G.cast<float>());
    EXPECT_LE((Hf.cast<double>() - Hb).cwiseAbs().maxCoeff(), 1e-5 * Hb.cwiseAbs().maxCoeff()) << rep;
  }
}

TEST(GwH, SparsePlanPathMatchesBruteForce) {
  // At most 30 of 384 entries non-zero (some rows empty), below kGwSparseFraction: gw_h forms
  // G Cq from the non-zeros.
  std::mt19937 rng(5);
  for (int rep = 0; rep < 2; ++rep) {
    Mat<double> Cp = rnd(16, 16, rng), Cq = rnd(24, 24, rng);
    if (rep == 0) Cp = (Cp + Cp.transpose()).eval();  // symmetric Cp: no Cp^T copy
    Mat<double> G = Mat<double>::Zero(16, 24);
    for (int k = 0; k < 30; ++k) G(int(rng() % 14), int(rng() % 24)) = 0.1 + double(rng() % 100) / 50;
    GwWorkspace<double> ws;
    ws.prepare(Cp, Cq);
    Mat<double> H;
    gw_h(Cp, Cq, G, ws, H);
    EXPECT_TRUE(ws.last_sparse) << ws.last_nnz;
    const Mat<double> Hb = gw_h_bruteforce(Cp, Cq, G);
    EXPECT_LE((H - Hb).cwiseAbs().maxCoeff(), 1e-12 * Hb.cwiseAbs().maxCoeff()) << rep;
  }
}

TEST(GwObjective, SparseFormEqualsHTimesGSummedAndTheQuadrupleSum) {
  // <H(G), G> without H: against sum_kl H_kl G_kl by the brute-force H, on sparse plans with
  // empty rows and columns, symmetric and asymmetric Cp, Cq, in double and float.
  std::mt19937 rng(11);
  for (int rep = 0; rep < 3; ++rep) {
    Mat<double> Cp = rnd(16, 16, rng), Cq = rnd(24, 24, rng);
    if (rep == 0) Cp = (Cp + Cp.transpose()).eval();
    if (rep == 1) Cq = (Cq + Cq.transpose()).eval();
    Mat<double> G = Mat<double>::Zero(16, 24);
    for (int k = 0; k < 30; ++k) G(int(rng() % 14), int(rng() % 22)) = 0.1 + double(rng() % 100) / 50;
    SparsePlan<double> S;
    ASSERT_TRUE(sparse_plan_from(G, S));
    Vec<double> r, c;
    sparse_plan_sums(S, r, c);
    GwWorkspace<double> ws;
    ws.prepare(Cp, Cq);
    Mat<double> X;
    const double gw = gw_objective_sparse(Cp, Cq, S, r, c, ws, X);
    const double ref = (gw_h_bruteforce(Cp, Cq, G).array() * G.array()).sum();
    EXPECT_NEAR(gw, ref, 1e-13 * ref) << rep;
    EXPECT_LE((X - G * Cq).cwiseAbs().maxCoeff(), 1e-13 * (G * Cq).cwiseAbs().maxCoeff());  // X = G Cq
    EXPECT_TRUE(ws.last_sparse);
    EXPECT_EQ(ws.last_nnz, S.nnz());

    SparsePlan<float> Sf;
    ASSERT_TRUE(sparse_plan_from(Mat<float>(G.cast<float>()), Sf));
    Vec<float> rf, cf;
    sparse_plan_sums(Sf, rf, cf);
    GwWorkspace<float> wf;
    wf.prepare(Cp.cast<float>(), Cq.cast<float>());
    Mat<float> Xf;
    EXPECT_NEAR(gw_objective_sparse<float>(Cp.cast<float>(), Cq.cast<float>(), Sf, rf, cf, wf, Xf), ref, 1e-5 * ref);
  }
}

TEST(GwObjective, EmptyPlanGivesZeroAndWrongShapesThrow) {
  std::mt19937 rng(2);
  const Mat<double> Cp = rnd(5, 5, rng), Cq = rnd(7, 7, rng);
  SparsePlan<double> S;
  ASSERT_TRUE(sparse_plan_from(Mat<double>(Mat<double>::Zero(5, 7)), S));
  Vec<double> r, c;
  sparse_plan_sums(S, r, c);
  GwWorkspace<double> ws;
  ws.prepare(Cp, Cq);
  Mat<double> X;
  EXPECT_EQ(gw_objective_sparse(Cp, Cq, S, r, c, ws, X), 0.0);
  const Vec<double> r_bad = Vec<double>::Zero(4);
  EXPECT_THROW(gw_objective_sparse(Cp, Cq, S, r_bad, c, ws, X), Error);
  GwWorkspace<double> other;
  other.prepare(Cq, Cp);  // prepared for swapped sizes
  EXPECT_THROW(gw_objective_sparse(Cp, Cq, S, r, c, other, X), Error);
}

TEST(GwH, SupportFloorIsTheLargestEntryTimesTwoToTheMinusDigitsPlus8OverNM) {
  EXPECT_EQ(gw_h_support_floor(1.0, 1024, 1024), std::ldexp(1.0, -61 - 20));
  EXPECT_EQ(gw_h_support_floor(3.0f, 16, 4), 3.0f * std::ldexp(1.0f, -32 - 6));
  EXPECT_EQ(gw_h_support_floor(0.0, 5, 7), 0.0);
}

TEST(GwH, EntriesBelowTheSupportFloorAreLeftOutWithinRounding) {
  // A peaked plan as at eps = 0.001: 30 entries of order one, every other entry non-zero but
  // tiny (1e-300 .. 1e-25 of the largest, the floor being 2^-61 / 384 = 1.1e-21). Every entry is
  // above exp's underflow, so by non-zeros alone H would be dense; below the floor it is sparse
  // and still matches the brute-force sum over all 384 entries to rounding.
  std::mt19937 rng(8);
  const Mat<double> Cp = rnd(16, 16, rng), Cq = rnd(24, 24, rng);
  Mat<double> G(16, 24);
  for (long t = 0; t < G.size(); ++t) G.data()[t] = std::pow(10.0, -25.0 - double(rng() % 276));
  for (int k = 0; k < 30; ++k) G(int(rng() % 16), int(rng() % 24)) = 0.1 + double(rng() % 100) / 50;
  const long big = (G.array() > 1e-3).count();
  GwWorkspace<double> ws;
  ws.prepare(Cp, Cq);
  Mat<double> H;
  gw_h(Cp, Cq, G, ws, H);
  EXPECT_TRUE(ws.last_sparse);
  EXPECT_EQ(ws.last_nnz, big);
  const Mat<double> Hb = gw_h_bruteforce(Cp, Cq, G);
  EXPECT_LE((H - Hb).cwiseAbs().maxCoeff(), 1e-13 * Hb.cwiseAbs().maxCoeff());

  // A tail just above the floor (1e-20 of the largest) is kept, so the plan stays dense.
  G = G.cwiseMax(1e-20 * G.maxCoeff());
  gw_h(Cp, Cq, G, ws, H);
  EXPECT_FALSE(ws.last_sparse);
  EXPECT_LE((H - gw_h_bruteforce(Cp, Cq, G)).cwiseAbs().maxCoeff(), 1e-13 * Hb.cwiseAbs().maxCoeff());

  // sparse_plan_from with the floor keeps exactly the entries at or above it; max_nnz refuses.
  SparsePlan<double> S;
  const double floor = gw_h_support_floor(G.maxCoeff(), 16, 24);
  EXPECT_TRUE(sparse_plan_from(G, S, 1e-10));
  EXPECT_EQ(S.nnz(), (G.array() >= 1e-10).count());
  EXPECT_FALSE(sparse_plan_from(G, S, floor, 100));
}

TEST(GwH, SparsePlanHoldsTheNonZerosAndTheirSums) {
  // What the solver hands to gw_h_sparse: the non-zeros in column order, r = G 1, c = G^T 1.
  std::mt19937 rng(6);
  const Mat<double> Cp = rnd(12, 12, rng), Cq = rnd(9, 9, rng);
  Mat<double> G = Mat<double>::Zero(12, 9);
  for (int k = 0; k < 15; ++k) G(int(rng() % 10), int(rng() % 9)) = 0.5 + double(rng() % 100) / 25;
  SparsePlan<double> S;
  sparse_plan_from(G, S);
  EXPECT_EQ(S.nnz(), (G.array() != 0).count());
  Mat<double> back = Mat<double>::Zero(12, 9);
  for (long j = 0; j < 9; ++j)
    for (long t = S.col_ptr[j]; t < S.col_ptr[j + 1]; ++t) {
      if (t > S.col_ptr[j]) {
        EXPECT_LT(S.row[t - 1], S.row[t]);  // rows increase within a column
      }
      back(S.row[t], j) = S.val[t];
    }
  EXPECT_EQ(back, G);
  Vec<double> r, c;
  sparse_plan_sums(S, r, c);
  EXPECT_LE((r - G.rowwise().sum()).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LE((c - G.colwise().sum().transpose()).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_EQ(r[10], 0.0);  // rows 10, 11 are empty
  GwWorkspace<double> ws;
  ws.prepare(Cp, Cq);
  Mat<double> H;
  gw_h_sparse(Cp, Cq, S, r, c, ws, H);
  const Mat<double> Hb = gw_h_bruteforce(Cp, Cq, G);
  EXPECT_LE((H - Hb).cwiseAbs().maxCoeff(), 1e-12 * Hb.cwiseAbs().maxCoeff());
}

TEST(GwH, SparsePlanKeepsEntriesAtOrAboveTheFloor) {
  // floor 1e-6: 1e-6 and 1.5e-6 are kept (at and just above), 0.5e-6 and 0 are not; negative
  // entries by their magnitude.
  Mat<double> G = Mat<double>::Zero(3, 2);
  G << 1e-6, 0.5e-6, 1.5e-6, 0, -2e-6, 0.3;
  SparsePlan<double> S;
  ASSERT_TRUE(sparse_plan_from(G, S, 1e-6, 6));
  EXPECT_EQ(S.nnz(), 4);
  EXPECT_EQ(S.col_ptr, (std::vector<long>{0, 3, 4}));
  EXPECT_EQ(S.row, (std::vector<int>{0, 1, 2, 2}));
  EXPECT_EQ(S.val, (std::vector<double>{1e-6, 1.5e-6, -2e-6, 0.3}));
  EXPECT_FALSE(sparse_plan_from(G, S, 1e-6, 3));  // more than max_nnz: not sparse
}

TEST(GwH, RankOneFormMatchesGeneral) {
  std::mt19937 rng(4);
  const Mat<double> Cp = rnd(9, 9, rng), Cq = rnd(7, 7, rng);
  const Vec<double> mu = rnd(9, 1, rng), nu = rnd(7, 1, rng);
  GwWorkspace<double> ws;
  ws.prepare(Cp, Cq);
  Mat<double> H1;
  gw_h_rank1<double>(Cp, Cq, mu, nu, ws, H1);
  const Mat<double> Hb = gw_h_bruteforce(Cp, Cq, mu * nu.transpose());
  EXPECT_LE((H1 - Hb).cwiseAbs().maxCoeff(), 1e-12 * Hb.cwiseAbs().maxCoeff());
}

TEST(GwH, BackwardMatchesCentralDifferences) {
  std::mt19937 rng(5);
  const Mat<double> Cp = rnd(5, 5, rng), Cq = rnd(4, 4, rng), G = rnd(5, 4, rng), W = rnd(5, 4, rng);
  auto loss = [&](const Mat<double>& a, const Mat<double>& b, const Mat<double>& g) {
    return (gw_h<double>(a, b, g).array() * W.array()).sum();
  };
  GwWorkspace<double> ws;
  ws.prepare(Cp, Cq);
  Mat<double> dG = Mat<double>::Zero(5, 4), dCp = Mat<double>::Zero(5, 5), dCq = Mat<double>::Zero(4, 4);
  gw_h_backward<double>(Cp, Cq, G, W, ws, &dG, &dCp, &dCq);
  const double h = 1e-6;
  auto fd = [&](auto perturb) {
    return (perturb(h) - perturb(-h)) / (2 * h);
  };
  for (long t = 0; t < G.size(); ++t)
    EXPECT_NEAR(dG.data()[t], fd([&](double e) { Mat<double> g = G; g.data()[t] += e; return loss(Cp, Cq, g); }), 1e-7);
  for (long t = 0; t < Cp.size(); ++t)
    EXPECT_NEAR(dCp.data()[t], fd([&](double e) { Mat<double> a = Cp; a.data()[t] += e; return loss(a, Cq, G); }), 1e-7);
  for (long t = 0; t < Cq.size(); ++t)
    EXPECT_NEAR(dCq.data()[t], fd([&](double e) { Mat<double> b = Cq; b.data()[t] += e; return loss(Cp, b, G); }), 1e-7);
}

}  // namespace
}  // namespace cotreg::ot

#include "kpconv/kpconv_op.h"

#include <gtest/gtest.h>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "common/check.h"
#include "kpconv/kernel_points.h"
#include "tests/kpconv/test_util.h"

namespace cotreg {
namespace {

using test::max_rel_diff;

// A KPConv problem on a surface patch: supports at density ~ n_supports / side^2, queries either
// the supports themselves (conv) or a random subset (strided), neighbours within 2.5 voxel.
template <typename T>
struct Problem {
  std::vector<T> queries, supports, kp, feats, weights;
  std::vector<int32_t> nb;
  KpconvGeometry<T> g;
  int64_t Cin, Cout;

  Problem(int64_t M, int64_t Cin_, int64_t Cout_, bool strided, bool normalize, uint32_t seed,
          int64_t limit = 38, int K = 15)
      : Cin(Cin_), Cout(Cout_) {
    const double voxel = 1.0 / std::sqrt(double(M));  // ~one support per voxel^2 on a unit patch
    supports = test::surface_cloud<T>(M, 1.0, seed);
    if (strided) {
      for (int64_t j = 0; j < M; j += 3)
        for (int c = 0; c < 3; ++c) queries.push_back(supports[j * 3 + c]);
    } else {
      queries = supports;
    }
    const double radius = 2.5 * voxel;
    int64_t H = 0;
    nb = test::brute_radius_neighbors(queries, supports, radius, limit, &H);
    KernelDispositionOptions ko;
    ko.num_candidates = 2;
    ko.num_points = K;
    const KernelPoints kpd = kpconv_layer_kernel_points(kpconv_kernel_disposition(ko).points, radius, seed);
    for (int k = 0; k < kpd.rows(); ++k)
      for (int c = 0; c < 3; ++c) kp.push_back(T(kpd(k, c)));
    // Features mostly positive so the neighbour count of the normalisation varies.
    feats = test::random_values<T>(M * Cin, seed + 1, -0.5, 1.0);
    weights = test::random_values<T>(K * Cin * Cout, seed + 2);
    g.queries = queries.data(), g.supports = supports.data(), g.neighbors = nb.data();
    g.kernel_points = kp.data();
    g.N = int64_t(queries.size() / 3), g.M = M, g.H = H, g.K = K;
    g.sigma = T(2.0 * voxel);
    g.normalize = normalize;
  }

  std::vector<T> forward() const {
    std::vector<T> out(g.N * Cout), scale(g.N);
    kpconv_forward(out.data(), scale.data(), g, feats.data(), weights.data(), Cin, Cout);
    return out;
  }
  // Loss L = sum(out .* G).
  T loss(const std::vector<T>& G) const {
    const auto out = forward();
    double s = 0;
    for (size_t i = 0; i < out.size(); ++i) s += double(out[i]) * double(G[i]);
    return T(s);
  }
};

template <typename T>
struct Grads {
  std::vector<T> dfeats, dweights, dqueries, dsupports;
};

template <typename T>
Grads<T> fast_grads(const Problem<T>& p, const std::vector<T>& dout) {
  const auto& g = p.g;
  std::vector<T> out(g.N * p.Cout), scale(g.N);
  kpconv_forward(out.data(), scale.data(), g, p.feats.data(), p.weights.data(), p.Cin, p.Cout);
  Grads<T> r{std::vector<T>(g.M * p.Cin, 0), std::vector<T>(g.K * p.Cin * p.Cout, 0),
             std::vector<T>(g.N * 3, 0), std::vector<T>(g.M * 3, 0)};
  kpconv_backward(r.dfeats.data(), r.dweights.data(), r.dqueries.data(), r.dsupports.data(),
                  dout.data(), scale.data(), g, p.feats.data(), p.weights.data(), p.Cin,
                  p.Cout);
  return r;
}

template <typename T>
Grads<T> naive_grads(const Problem<T>& p, const std::vector<T>& dout) {
  const auto& g = p.g;
  Grads<T> r{std::vector<T>(g.M * p.Cin, 0), std::vector<T>(g.K * p.Cin * p.Cout, 0),
             std::vector<T>(g.N * 3, 0), std::vector<T>(g.M * 3, 0)};
  kpconv_backward_naive(r.dfeats.data(), r.dweights.data(), r.dqueries.data(), r.dsupports.data(),
                        dout.data(), g, p.feats.data(), p.weights.data(), p.Cin, p.Cout);
  return r;
}

TEST(KpconvOp, ForwardMatchesNaive) {
  for (bool strided : {false, true}) {
    for (bool normalize : {false, true}) {
      Problem<double> pd(300, 5, 4, strided, normalize, 11);
      std::vector<double> ref(pd.g.N * pd.Cout);
      kpconv_forward_naive(ref.data(), pd.g, pd.feats.data(), pd.weights.data(), pd.Cin, pd.Cout);
      EXPECT_LT(max_rel_diff(pd.forward(), ref), 1e-13) << strided << normalize;

      Problem<float> pf(300, 5, 4, strided, normalize, 11);
      EXPECT_LT(max_rel_diff(pf.forward(), ref), 2e-6) << strided << normalize;
    }
  }
}

TEST(KpconvOp, BackwardMatchesNaive) {
  for (bool strided : {false, true}) {
    Problem<double> p(300, 6, 3, strided, true, 12);
    const auto dout = test::random_values<double>(p.g.N * p.Cout, 5);
    const auto a = fast_grads(p, dout), b = naive_grads(p, dout);
    EXPECT_LT(max_rel_diff(a.dfeats, b.dfeats), 1e-12);
    EXPECT_LT(max_rel_diff(a.dweights, b.dweights), 1e-12);
    EXPECT_LT(max_rel_diff(a.dqueries, b.dqueries), 1e-12);
    EXPECT_LT(max_rel_diff(a.dsupports, b.dsupports), 1e-12);
  }
}

// The float kernels scan the kernel points 16 at a time (AVX-512 builds): K = 15 fills one group
// of lanes but for the padding, K = 20 takes two. Forward and all four gradients against the
// double-precision naive loops; the tolerances are float rounding over ~38 neighbours.
TEST(KpconvOp, FloatKernelsMatchNaiveForOneAndTwoGroupsOfKernelPoints) {
  for (int K : {15, 20}) {
    for (bool strided : {false, true}) {
      Problem<float> pf(400, 7, 5, strided, true, 13, 38, K);
      Problem<double> pd(400, 7, 5, strided, true, 13, 38, K);
      ASSERT_EQ(pf.g.K, K);
      std::vector<double> ref(pd.g.N * pd.Cout);
      kpconv_forward_naive(ref.data(), pd.g, pd.feats.data(), pd.weights.data(), pd.Cin, pd.Cout);
      EXPECT_LT(max_rel_diff(pf.forward(), ref), 2e-6) << K << strided;
      const auto dout_d = test::random_values<double>(pd.g.N * pd.Cout, 9);
      const std::vector<float> dout_f(dout_d.begin(), dout_d.end());
      const auto a = fast_grads(pf, dout_f);
      const auto b = naive_grads(pd, dout_d);
      EXPECT_LT(max_rel_diff(a.dfeats, b.dfeats), 2e-6) << K << strided;
      EXPECT_LT(max_rel_diff(a.dweights, b.dweights), 2e-6) << K << strided;
      EXPECT_LT(max_rel_diff(a.dqueries, b.dqueries), 1e-5) << K << strided;
      EXPECT_LT(max_rel_diff(a.dsupports, b.dsupports), 1e-5) << K << strided;
    }
  }
}

// Central differences in double on every input the backward differentiates.
TEST(KpconvOp, GradcheckDouble) {
  const test::OmpThreads one(1);
  for (bool strided : {false, true}) {
    Problem<double> p(60, 3, 2, strided, true, 21);
    const auto G = test::random_values<double>(p.g.N * p.Cout, 9);
    const auto a = fast_grads(p, G);
    const double h = 1e-6;
    auto check = [&](std::vector<double>& x, const std::vector<double>& grad, const char* what) {
      double worst = 0, scale = 1e-12;
      for (size_t i = 0; i < x.size(); ++i) {
        const double x0 = x[i];
        x[i] = x0 + h;
        const double lp = p.loss(G);
        x[i] = x0 - h;
        const double lm = p.loss(G);
        x[i] = x0;
        worst = std::max(worst, std::abs((lp - lm) / (2 * h) - grad[i]));
        scale = std::max(scale, std::abs(grad[i]));
      }
      EXPECT_LT(worst / scale, 1e-6) << what << " strided=" << strided << " max|grad|=" << scale;
    };
    check(p.feats, a.dfeats, "feats");
    check(p.weights, a.dweights, "weights");
    check(p.supports, a.dsupports, "supports");
    if (strided) check(p.queries, a.dqueries, "queries");
  }
}

TEST(KpconvOp, ShadowColumnsContributeNothing) {
  Problem<float> p(200, 4, 3, false, true, 31);
  const auto out = p.forward();
  // Widen the table with extra shadow columns: bit-identical output.
  std::vector<int32_t> wide(p.g.N * (p.g.H + 5), int32_t(p.g.M));
  for (int64_t q = 0; q < p.g.N; ++q)
    std::copy(&p.nb[q * p.g.H], &p.nb[(q + 1) * p.g.H], &wide[q * (p.g.H + 5)]);
  p.nb = wide;
  p.g.neighbors = p.nb.data();
  p.g.H += 5;
  EXPECT_EQ(p.forward(), out);
}

// One query at the origin and supports at the origin with the given features (Cin = Cout = 1,
// W_0 = 1): only kernel point 0 (the origin) reaches them, with full influence; the last
// neighbour slot is a shadow.
struct CentreOnlyProblem {
  std::vector<float> q = {0, 0, 0}, s, kp, f, w;
  std::vector<int32_t> nb;
  KpconvGeometry<float> g;
  explicit CentreOnlyProblem(std::vector<float> feats)
      : s(3 * feats.size(), 0.f), kp(15 * 3, 10.f), f(std::move(feats)), w(15, 0.f) {
    kp[0] = kp[1] = kp[2] = 0.f;
    w[0] = 1.f;
    for (int32_t j = 0; j <= int32_t(f.size()); ++j) nb.push_back(j);
    g.queries = q.data(), g.supports = s.data(), g.neighbors = nb.data(),
    g.kernel_points = kp.data();
    g.N = 1, g.M = int64_t(f.size()), g.H = g.M + 1, g.K = 15, g.sigma = 1.f;
  }
  // (output, scale)
  std::pair<float, float> forward(bool normalize) {
    g.normalize = normalize;
    float out, scale;
    kpconv_forward(&out, &scale, g, f.data(), w.data(), 1, 1);
    return {out, scale};
  }
};

TEST(KpconvOp, NormalisationCountsNeighboursWithPositiveFeatureSum) {
  // Feature sums +1, +2, -4 (and the shadow slot): the count is 2.
  CentreOnlyProblem p({1, 2, -4});
  EXPECT_FLOAT_EQ(p.forward(false).first, -1.f);
  const auto [out, scale] = p.forward(true);
  EXPECT_FLOAT_EQ(out, -0.5f);
  EXPECT_FLOAT_EQ(scale, 0.5f);
}

TEST(KpconvOp, IdenticalResultsForOneAndTwoThreads) {
#ifdef COTREG_HAVE_OPENMP
  Problem<float> p(3000, 32, 32, false, true, 41);
  const auto dout = test::random_values<float>(p.g.N * p.Cout, 6);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const auto out1 = p.forward();
  const auto g1 = fast_grads(p, dout);
  omp_set_num_threads(2);
  const auto out2 = p.forward();
  const auto g2 = fast_grads(p, dout);
  omp_set_num_threads(saved);
  EXPECT_EQ(out1, out2);
  EXPECT_EQ(g1.dfeats, g2.dfeats);
  EXPECT_EQ(g1.dweights, g2.dweights);
  EXPECT_EQ(g1.dsupports, g2.dsupports);
  EXPECT_EQ(g1.dqueries, g2.dqueries);
#else
  GTEST_SKIP() << "built without OpenMP: thread-count determinism cannot be exercised";
#endif
}

TEST(KpconvOp, BackwardAccumulates) {
  Problem<double> p(100, 3, 2, false, true, 51);
  const auto dout = test::random_values<double>(p.g.N * p.Cout, 7);
  const auto once = fast_grads(p, dout);
  std::vector<double> out(p.g.N * p.Cout), scale(p.g.N);
  kpconv_forward(out.data(), scale.data(), p.g, p.feats.data(), p.weights.data(), p.Cin, p.Cout);
  std::vector<double> df(p.g.M * p.Cin, 1.0);
  kpconv_backward<double>(df.data(), nullptr, nullptr, nullptr, dout.data(), scale.data(), p.g,
                  p.feats.data(), p.weights.data(), p.Cin, p.Cout);
  for (size_t i = 0; i < df.size(); ++i) EXPECT_NEAR(df[i], 1.0 + once.dfeats[i], 1e-12);
}

TEST(KpconvOp, RejectsOutOfRangeNeighbourAndBadSigma) {
  Problem<float> p(50, 2, 2, false, true, 61);
  p.g.validate();
  p.nb[7] = int32_t(p.g.M + 1);
  EXPECT_THROW(p.g.validate(), Error);
  p.nb[7] = -1;
  EXPECT_THROW(p.g.validate(), Error);
  p.nb[7] = 0;
  p.g.sigma = 0.f;
  EXPECT_THROW(p.g.validate(), Error);
  p.g.sigma = INFINITY;
  EXPECT_THROW(p.g.validate(), Error);
}

// PyTorch implementation of the same formula (tests/fixtures/gen_kpconv_op.py): forward and
// gradients of sum(out .* G) in float32, for a conv and a strided layer, with and without the
// neighbour-count normalisation.
TEST(KpconvOp, MatchesTorchFixture) {
  const auto fx = test::read_fixture(std::string(COTREG_SOURCE_DIR) + "/tests/fixtures/kpconv/kpconv_op.txt");
  for (const std::string tag : {"conv", "strided"}) {
    const auto shape = fx.shapes.at(tag + ".neighbors");
    const auto qs = test::cast<float>(fx.at(tag + ".queries"));
    const auto ss = test::cast<float>(fx.at("supports"));
    const auto kp = test::cast<float>(fx.at("kernel_points"));
    const auto f = test::cast<float>(fx.at("feats"));
    const auto w = test::cast<float>(fx.at("weights"));
    const auto G = test::cast<float>(fx.at(tag + ".G"));
    const auto nbd = fx.at(tag + ".neighbors");
    std::vector<int32_t> nb(nbd.begin(), nbd.end());
    KpconvGeometry<float> g;
    g.queries = qs.data(), g.supports = ss.data(), g.neighbors = nb.data(), g.kernel_points = kp.data();
    g.N = shape.first, g.H = shape.second, g.M = int64_t(ss.size() / 3), g.K = int64_t(kp.size() / 3);
    g.sigma = float(fx.at("sigma")[0]);
    const int64_t Cin = fx.shapes.at("feats").second;
    const int64_t Cout = int64_t(w.size()) / (g.K * Cin);
    g.validate();
    for (const std::string norm : {"plain", "norm"}) {
      g.normalize = norm == "norm";
      std::vector<float> out(g.N * Cout), scale(g.N);
      kpconv_forward(out.data(), scale.data(), g, f.data(), w.data(), Cin, Cout);
      std::vector<float> df(f.size(), 0.f), dw(w.size(), 0.f);
      kpconv_backward<float>(df.data(), dw.data(), nullptr, nullptr, G.data(), scale.data(), g,
                      f.data(), w.data(), Cin, Cout);
      const std::string p = tag + "." + norm + ".";
      EXPECT_LT(max_rel_diff(out, fx.at(p + "out")), 1e-5) << p;
      EXPECT_LT(max_rel_diff(df, fx.at(p + "dfeats")), 1e-5) << p;
      EXPECT_LT(max_rel_diff(dw, fx.at(p + "dweights")), 1e-5) << p;
    }
  }
}

// N = 1600 queries: the weight gradient is summed in 3 chunks of the 7 row blocks (7 / 3 does
// not divide), each into its own partial, added after: against the naive loops.
TEST(KpconvOp, WeightGradientSummedInSeveralChunksMatchesNaive) {
  Problem<double> p(1600, 3, 2, false, true, 71);
  ASSERT_GE(p.g.N / 512, 3);
  const auto dout = test::random_values<double>(p.g.N * p.Cout, 8);
  const auto a = fast_grads(p, dout), b = naive_grads(p, dout);
  EXPECT_LT(max_rel_diff(a.dweights, b.dweights), 1e-12);
}

// A query whose neighbours all have a feature sum <= 0 counts none of them: the scale is 1 (the
// count is floored at one), not 1 / 0.
TEST(KpconvOp, NormalisationOfAQueryWithoutPositiveNeighboursIsOne) {
  CentreOnlyProblem p({-1, 0});
  const auto [out, scale] = p.forward(true);
  EXPECT_FLOAT_EQ(scale, 1.f);
  EXPECT_FLOAT_EQ(out, -1.f);
}

}  // namespace
}  // namespace cotreg

#include "kpconv/max_pool.h"

#include <gtest/gtest.h>

#include "autograd/gradcheck.h"
#include "autograd/ops/elementwise.h"
#include "autograd/ops/reduce.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace cotreg {
namespace {

NeighborTable table(std::vector<int32_t> v, int64_t rows, int64_t cols, int64_t shadow) {
  return NeighborTable{std::make_shared<NeighborIndex>(Eigen::Map<NeighborIndex>(v.data(), rows, cols)), shadow};
}

TEST(KpconvMaxPool, ShadowIsAZeroRowInTheMax) {
  // 3 supports, C = 2; row 0 = {0, 1}, row 1 = {2, shadow}, row 2 = {shadow, shadow}.
  ag::Tensor f = ag::Tensor::from_vector({3, 2}, {1, -2, 3, -4, -5, -6});
  ag::Tape tape;
  const auto out = kpconv_max_pool(tape, f, table({0, 1, 2, 3, 3, 3}, 3, 2, 3));
  EXPECT_EQ(out.to_vector(), (std::vector<float>{3, -2, 0, 0, 0, 0}));
}

TEST(KpconvMaxPool, GradientGoesToTheArgmax) {
  ag::TensorD f = ag::TensorD::from_vector({3, 2}, {1, -2, 3, -4, -5, -6});
  f.set_requires_grad();
  ag::Tape tape;
  auto out = kpconv_max_pool(tape, f, table({0, 1, 2, 3, 1, 0}, 3, 2, 3));
  ag::backward(tape, out);
  // row 0 -> (1, 0), row 1: c0 shadow 0 > -5 (no grad), c1 shadow; row 2 -> (1, 0) again.
  EXPECT_EQ(f.grad().to_vector(), (std::vector<double>{0, 2, 2, 0, 0, 0}));
}

TEST(KpconvMaxPool, GradcheckAwayFromTies) {
  ag::TensorD f = ag::TensorD::randn({6, 3}, 4).set_requires_grad();
  const NeighborTable t = table({0, 1, 2, 3, 4, 5, 5, 6, 2, 1, 0, 6}, 4, 3, 6);
  const auto r = ag::gradcheck([&](ag::Tape& tp, const std::vector<ag::TensorD>& in) {
    return kpconv_max_pool(tp, in[0], t);
  }, {f});
  EXPECT_TRUE(r.ok) << r.report;
}

// The row-at-a-time max against a per-channel scan over the neighbours (strictly greater
// replaces, so ties and NaN keep the earlier neighbour): values and argmax (through the gradient
// of sum(out .* G)), with ties from coarse values, NaNs, negative rows below the shadow's 0, and
// rows of shadows.
TEST(KpconvMaxPool, RowsAtATimeMatchAPerChannelScanWithTiesAndNaN) {
  const int64_t M = 40, C = 37, N = 25, H = 9;
  std::mt19937 rng(5);
  std::vector<float> fv(M * C);
  for (auto& v : fv) v = float(int(rng() % 7) - 4);  // {-4 .. 2}: many ties, many below 0
  for (int k = 0; k < 30; ++k) fv[rng() % fv.size()] = NAN;
  std::vector<int32_t> nb(N * H);
  for (auto& j : nb) j = int32_t(rng() % (M + 4));  // ~10 % shadows (>= M)
  for (auto& j : nb) j = std::min<int32_t>(j, M);
  for (int64_t h = 0; h < H; ++h) nb[3 * H + h] = int32_t(M);  // a row of shadows only
  std::vector<float> want(N * C), Gv(N * C);
  std::vector<double> want_dx(M * C, 0.0);
  for (auto& g : Gv) g = float(rng() % 5 + 1);
  for (int64_t q = 0; q < N; ++q)
    for (int64_t c = 0; c < C; ++c) {
      float best = nb[q * H] < M ? fv[nb[q * H] * C + c] : 0.f;
      int32_t bj = nb[q * H];
      for (int64_t h = 1; h < H; ++h) {
        const int32_t j = nb[q * H + h];
        const float v = j < M ? fv[j * C + c] : 0.f;
        if (v > best) best = v, bj = j;
      }
      want[q * C + c] = best;
      if (bj < M) want_dx[bj * C + c] += Gv[q * C + c];
    }
  ag::Tensor f = ag::Tensor::from_vector({M, C}, fv).set_requires_grad();
  ag::Tape tape;
  const auto out = kpconv_max_pool(tape, f, table(nb, N, H, M));
  ag::Tensor G = ag::Tensor::from_vector({N, C}, Gv);
  ag::Tensor loss = ag::sum_all(tape, ag::mul(tape, out, G));
  ag::backward(tape, loss);
  const auto got = out.to_vector();
  for (int64_t i = 0; i < N * C; ++i) {
    if (std::isnan(want[i])) EXPECT_TRUE(std::isnan(got[i])) << i;
    else EXPECT_EQ(got[i], want[i]) << i;
  }
  const auto dx = f.grad().to_vector();
  for (int64_t i = 0; i < M * C; ++i) EXPECT_EQ(double(dx[i]), want_dx[i]) << i;
}

TEST(KpconvMaxPool, RejectsMismatchedTable) {
  ag::Tensor f = ag::Tensor::zeros({3, 2});
  ag::Tape tape;
  EXPECT_THROW(kpconv_max_pool(tape, f, table({0, 1}, 1, 2, 4)), Error);
  EXPECT_THROW(kpconv_max_pool(tape, f, table({0, 5}, 1, 2, 3)), Error);
}

}  // namespace
}  // namespace cotreg

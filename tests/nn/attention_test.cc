#include "nn/attention.h"

#include <gtest/gtest.h>

#include <cmath>

#include "autograd/gemm.h"
#include "autograd/ops.h"
#include "tests/autograd/test_util.h"
#include "tests/error_message.h"

namespace cotreg::nn {
namespace {

using ag::Tape;
using ag::TensorD;
using In = std::vector<TensorD>;

// Direct per-head loops: the naive reference for mha_forward.
std::vector<double> mha_naive(const MultiHeadAttentionT<double>& m, const TensorD& x, const TensorD& y, const ag::Mask* mask) {
  const int64_t E = m.embed_dim(), H = m.heads, d = E / H, N = x.shape[0], M = y.shape[0];
  auto proj = [&](const TensorD& in, int64_t k, int64_t r, int64_t c) {
    double s = m.in_proj_bias.data()[k * E + c];
    for (int64_t j = 0; j < E; ++j) s += in.data()[r * E + j] * m.in_proj_weight.data()[(k * E + c) * E + j];
    return s;
  };
  std::vector<double> o(N * E, 0.0), out(N * E, 0.0);
  for (int64_t h = 0; h < H; ++h)
    for (int64_t i = 0; i < N; ++i) {
      std::vector<double> s(M);
      double mx = -INFINITY;
      for (int64_t j = 0; j < M; ++j) {
        double dot = 0;
        for (int64_t c = h * d; c < (h + 1) * d; ++c) dot += proj(x, 0, i, c) * proj(y, 1, j, c);
        s[j] = mask && mask->data()[i * M + j] ? -INFINITY : dot / std::sqrt(double(d));
        mx = std::max(mx, s[j]);
      }
      double z = 0;
      for (int64_t j = 0; j < M; ++j) z += s[j] == -INFINITY ? 0 : std::exp(s[j] - mx);
      for (int64_t j = 0; j < M; ++j) {
        const double a = s[j] == -INFINITY ? 0 : std::exp(s[j] - mx) / z;
        for (int64_t c = h * d; c < (h + 1) * d; ++c) o[i * E + c] += a * proj(y, 2, j, c);
      }
    }
  for (int64_t i = 0; i < N; ++i)
    for (int64_t c = 0; c < E; ++c) {
      double s = m.out_proj_bias.data()[c];
      for (int64_t j = 0; j < E; ++j) s += o[i * E + j] * m.out_proj_weight.data()[c * E + j];
      out[i * E + c] = s;
    }
  return out;
}

MultiHeadAttentionT<double> make_mha() {
  MultiHeadAttentionT<double> m = mha_init<double>(8, 4, 3);
  m.in_proj_bias = TensorD::randn({24}, 4, 0.1).set_requires_grad();  // non-zero biases
  m.out_proj_bias = TensorD::randn({8}, 5, 0.1).set_requires_grad();
  return m;
}

TEST(Attention, SelfCrossAndMaskedMatchNaive) {
  MultiHeadAttentionT<double> m = make_mha();
  TensorD x = TensorD::randn({5, 8}, 1), y = TensorD::randn({3, 8}, 2);
  ag::Mask mask = ag::Mask::from_vector({5, 3}, {0, 1, 0, 1, 1, 0, 0, 0, 0, 0, 1, 1, 1, 0, 1});
  Tape t;
  for (auto [q, kv, mk] : {std::make_tuple(x, x, (const ag::Mask*)nullptr), std::make_tuple(x, y, (const ag::Mask*)nullptr),
                           std::make_tuple(x, y, (const ag::Mask*)&mask)}) {
    TensorD out = mha_forward(t, m, q, kv, mk);
    std::vector<double> ref = mha_naive(m, q, kv, mk);
    ASSERT_EQ(out.shape, ag::Shape({5, 8}));
    for (int64_t i = 0; i < out.numel(); ++i) EXPECT_NEAR(out.data()[i], ref[i], 1e-12);
  }
}

TEST(Attention, FullyMaskedQueryRowGivesBiasOnlyNotNaN) {
  MultiHeadAttentionT<double> m = make_mha();
  Tape t;
  ag::Mask all = ag::Mask::from_vector({2, 3}, {1, 1, 1, 0, 0, 0});
  TensorD out = mha_forward(t, m, TensorD::randn({2, 8}, 1), TensorD::randn({3, 8}, 2), &all);
  for (int c = 0; c < 8; ++c) EXPECT_DOUBLE_EQ(out.data()[c], m.out_proj_bias.data()[c]);
}

TEST(Attention, BackwardMatchesFiniteDiffSelfAndCross) {
  MultiHeadAttentionT<double> m = make_mha();
  ag::Mask mask = ag::Mask::from_vector({4, 3}, {0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 1, 0});
  auto run = [m](const ag::Mask* mk, bool self) {
    return [m, mk, self](Tape& t, const In& in) mutable {
      m.in_proj_weight = in[2];
      m.out_proj_weight = in[3];
      m.in_proj_bias = in[4];
      return mha_forward(t, m, in[0], self ? in[0] : in[1], mk);
    };
  };
  In cross{TensorD::randn({4, 8}, 1), TensorD::randn({3, 8}, 2), m.in_proj_weight.clone(), m.out_proj_weight.clone(),
           m.in_proj_bias.clone()};
  ag::testing::expect_gradcheck(run(nullptr, false), cross);
  ag::testing::expect_gradcheck(run(&mask, false), cross);
  ag::testing::expect_gradcheck(run(nullptr, true), cross);
}

TEST(Attention, ForwardAndGradientsIdenticalForOneAndTwoThreads) {
  MultiHeadAttention m = mha_init<float>(64, 4, 7);
  ag::Tensor x = ag::Tensor::randn({300, 64}, 1), y = ag::Tensor::randn({260, 64}, 2);
  x.set_requires_grad();
  auto run = [&](int threads) {
    ag::gemm_set_num_threads(threads);
    NamedParams p;
    mha_params(m, "", p);
    p.zero_grad();
    x.zero_grad();
    Tape t;
    ag::Tensor out = mha_forward(t, m, x, y);
    ag::Tensor loss = ag::sum_all(t, ag::mul(t, out, out));
    ag::backward(t, loss);
    std::vector<std::vector<float>> r{out.to_vector(), x.grad().to_vector()};
    for (auto& q : p.tensors) r.push_back(q.grad().to_vector());
    return r;
  };
  const auto one = run(1), two = run(2);
  ag::gemm_set_num_threads(2);
  ASSERT_EQ(one.size(), two.size());
  for (size_t k = 0; k < one.size(); ++k) EXPECT_EQ(one[k], two[k]) << "tensor " << k;
}

// torch's MultiheadAttention: in_proj_weight (3E, E) ~ xavier_uniform with fans (E, 3E).
TEST(Attention, InProjectionInitialisedAsTorchDoes) {
  const MultiHeadAttention m = mha_init<float>(64, 4, 3);
  double wmax = 0;
  for (float v : m.in_proj_weight.to_vector()) wmax = std::max(wmax, std::abs(double(v)));
  const double b = std::sqrt(6.0 / (64 + 3 * 64));
  EXPECT_LE(wmax, b);
  EXPECT_GT(wmax, 0.95 * b);
}

TEST(Attention, BadShapesAreClearErrors) {
  MultiHeadAttention m = mha_init<float>(8, 4, 1);
  Tape t;
  EXPECT_THROW(mha_forward(t, m, ag::Tensor::zeros({3, 8}), ag::Tensor::zeros({2, 6})), Error);
  ag::Mask bad = ag::Mask::from_vector({2, 2}, {0, 0, 0, 0});
  EXPECT_THROW(mha_forward(t, m, ag::Tensor::zeros({3, 8}), ag::Tensor::zeros({2, 8}), &bad), Error);
  // a key-only (M) mask would broadcast over the queries: refused, naming the shape it needs
  ag::Mask keys = ag::Mask::from_vector({2}, {0, 1});
  const std::string msg = test::error_message([&] {
    mha_forward(t, m, ag::Tensor::zeros({3, 8}), ag::Tensor::zeros({2, 8}), &keys);
  });
  EXPECT_NE(msg.find("must be (3, 2)"), std::string::npos) << msg;
  EXPECT_THROW(mha_init<float>(10, 4, 1), Error);
}

}  // namespace
}  // namespace cotreg::nn

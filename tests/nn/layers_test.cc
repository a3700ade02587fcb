#include "nn/layers.h"

#include <gtest/gtest.h>

#include <cmath>

#include "autograd/ops.h"
#include "nn/init.h"
#include "tests/autograd/test_util.h"

namespace cotreg::nn {
namespace {

using ag::Tape;
using ag::TensorD;
using In = std::vector<TensorD>;

TEST(Init, BoundsAndSeeding) {
  ag::Tensor k = kaiming_uniform<float>({64, 100}, 100, 1);
  ag::Tensor x = xavier_uniform<float>({64, 100}, 100, 64, 1);
  const double kb = 1.0 / std::sqrt(100.0), xb = std::sqrt(6.0 / 164);
  double kmax = 0, xmax = 0;
  for (float v : k.to_vector()) kmax = std::max(kmax, std::abs(double(v)));
  for (float v : x.to_vector()) xmax = std::max(xmax, std::abs(double(v)));
  EXPECT_LE(kmax, kb);
  EXPECT_GT(kmax, 0.95 * kb);
  EXPECT_LE(xmax, xb);
  EXPECT_GT(xmax, 0.95 * xb);
  EXPECT_EQ(kaiming_uniform<float>({5}, 3, 7).to_vector(), kaiming_uniform<float>({5}, 3, 7).to_vector());
  EXPECT_NE(seed_mix(1, 0), seed_mix(1, 1));
}

TEST(Init, LinearUsesFanInXavierItsGainAndAffineNormsStartAtTheIdentity) {
  // linear_init: torch's nn.Linear, weight (out, in) and bias ~ U(-1/sqrt(in), 1/sqrt(in)); with
  // (in, out) = (400, 200) a fan-out bound would be 1.4 times wider.
  const Linear l = linear_init<float>(400, 200, 3);
  for (const ag::Tensor* t : {&l.weight, &l.bias}) {
    double m = 0;
    for (float v : t->to_vector()) m = std::max(m, std::abs(double(v)));
    EXPECT_LE(m, 1.0 / std::sqrt(400.0));
    EXPECT_GT(m, 0.9 / std::sqrt(400.0));
  }
  ag::Tensor x = xavier_uniform<float>({64, 100}, 100, 64, 1, 2.0);
  double xmax = 0;
  for (float v : x.to_vector()) xmax = std::max(xmax, std::abs(double(v)));
  const double xb = 2.0 * std::sqrt(6.0 / 164);
  EXPECT_LE(xmax, xb);
  EXPECT_GT(xmax, 0.95 * xb);
  const Norm n = norm_init<float>(NormKind::kGroup, 8, true, 2);
  EXPECT_EQ(n.weight.to_vector(), std::vector<float>(8, 1.0f));
  EXPECT_EQ(n.bias.to_vector(), std::vector<float>(8, 0.0f));
  NamedParams p;
  norm_params(n, "gn.", p);
  EXPECT_EQ(p.names, std::vector<std::string>({"gn.weight", "gn.bias"}));
}

TEST(Layers, MlpWithoutFinalActivationEndsInThePlainLinearLayer) {
  MLPT<double> m = mlp_init<double>({3, 6, 4}, 5, 0.1, false);
  const TensorD x = TensorD::randn({7, 3}, 6);
  Tape t;
  const TensorD y = mlp_forward(t, m, x);
  const TensorD h = ag::leaky_relu(t, linear_forward(t, m.layers[0], x), 0.1);
  const TensorD ref = linear_forward(t, m.layers[1], h);
  ASSERT_EQ(y.shape, ref.shape);
  bool negative = false;
  for (int64_t i = 0; i < y.numel(); ++i) {
    EXPECT_NEAR(y.data()[i], ref.data()[i], 1e-14) << i;
    negative = negative || ref.data()[i] < -0.05;
  }
  EXPECT_TRUE(negative);  // an activation on the output would have scaled these
}

TEST(Layers, ParamsAreNamedAndRequireGrad) {
  MLP m = mlp_init<float>({4, 8, 3}, 1);
  NamedParams p;
  mlp_params(m, "mlp.", p);
  ASSERT_EQ(p.names, std::vector<std::string>({"mlp.0.weight", "mlp.0.bias", "mlp.1.weight", "mlp.1.bias"}));
  EXPECT_EQ(p.numel(), 4 * 8 + 8 + 8 * 3 + 3);
  for (const auto& t : p.tensors) EXPECT_TRUE(t.requires_grad());
  EXPECT_THROW(p.add("mlp.0.weight", p.tensors[0]), Error);
  GBlock g = gblock_init<float>(4, 6, 2);
  NamedParams gp;
  gblock_params(g, "g.", gp);
  EXPECT_EQ(gp.names, std::vector<std::string>({"g.linear.weight", "g.linear.bias"}));  // IN without affine
}

TEST(Layers, MlpBackwardMatchesFiniteDiffForInputAndParams) {
  MLPT<double> m = mlp_init<double>({3, 5, 2}, 3, 0.1, true);
  ag::testing::expect_gradcheck(
      [m](Tape& t, const In& in) mutable {
        m.layers[0].weight = in[1];
        m.layers[1].bias = in[2];
        return mlp_forward(t, m, in[0]);
      },
      {TensorD::randn({4, 3}, 1), m.layers[0].weight.clone(), m.layers[1].bias.clone()},
      [] { ag::GradcheckOptions o; o.kink_aware = true; return o; }());
}

TEST(Layers, GBlockIsLinearInstanceNormLeakyRelu) {
  GBlockT<double> g = gblock_init<double>(3, 4, 5, false, 0.2);
  Tape t;
  TensorD x = TensorD::randn({6, 3}, 1);
  TensorD y = gblock_forward(t, g, x);
  TensorD ref = ag::leaky_relu(t, ag::instance_norm(t, ag::linear(t, x, g.linear.weight, g.linear.bias), TensorD{}, TensorD{}), 0.2);
  for (int64_t i = 0; i < y.numel(); ++i) EXPECT_DOUBLE_EQ(y.data()[i], ref.data()[i]);
  // The default slope is CoFiNet's 0.1 (docs/decisions.md, "g^l"; the paper gives none): the
  // overlap attention's g-blocks are built with it.
  EXPECT_DOUBLE_EQ(gblock_init<double>(3, 4, 5).slope, 0.1);
  EXPECT_DOUBLE_EQ(mlp_init<double>({3, 4}, 5).slope, 0.1);
  GBlockT<double> ga = gblock_init<double>(3, 4, 5, true, 0.2);
  ag::testing::expect_gradcheck(
      [ga](Tape& t, const In& in) mutable {
        ga.linear.weight = in[1];
        ga.norm.weight = in[2];
        return gblock_forward(t, ga, in[0]);
      },
      {TensorD::randn({6, 3}, 2), ga.linear.weight.clone(), TensorD::randn({4}, 3)},
      [] { ag::GradcheckOptions o; o.kink_aware = true; return o; }());
}

TEST(Layers, GStackChainsThreeGBlocks) {
  std::vector<GBlockT<double>> g = gstack_init<double>({4, 6, 6, 5}, 9);
  ASSERT_EQ(g.size(), 3u);
  Tape t;
  TensorD x = TensorD::randn({7, 4}, 1);
  TensorD y = gstack_forward(t, g, x);
  TensorD ref = gblock_forward(t, g[2], gblock_forward(t, g[1], gblock_forward(t, g[0], x)));
  EXPECT_EQ(y.shape, ag::Shape({7, 5}));
  for (int64_t i = 0; i < y.numel(); ++i) EXPECT_DOUBLE_EQ(y.data()[i], ref.data()[i]);
  NamedParamsT<double> p;
  gstack_params(g, "g.", p);
  EXPECT_EQ(p.names.front(), "g.0.linear.weight");
  EXPECT_EQ(p.names.back(), "g.2.linear.bias");
}

TEST(Layers, BadConfigurationsAreClearErrors) {
  EXPECT_THROW(linear_init<float>(0, 3, 1), Error);
  EXPECT_THROW(mlp_init<float>({4}, 1), Error);
  EXPECT_THROW(norm_init<float>(NormKind::kGroup, 6, true, 4), Error);
  Tape t;
  Linear l = linear_init<float>(4, 3, 1);
  EXPECT_THROW(linear_forward(t, l, ag::Tensor::zeros({2, 5})), Error);
}

}  // namespace
}  // namespace cotreg::nn

#include "nn/optim.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <tuple>

#include "autograd/ops.h"
#include "nn/layers.h"

namespace cotreg::nn {
namespace {

using ag::Tape;
using ag::Tensor;

NamedParams one_param(std::vector<float> w, std::vector<float> g) {
  NamedParams p;
  Tensor t = Tensor::from_vector({static_cast<int64_t>(w.size())}, w).set_requires_grad();
  std::copy(g.begin(), g.end(), t.grad_data());
  p.add("w", t);
  return p;
}

TEST(Optim, AdamFirstStepsMatchHandComputation) {
  NamedParams p = one_param({1.0f, -2.0f}, {0.5f, -0.1f});
  AdamOptions o;
  o.lr = 0.1;
  Optimizer opt = adam_create(p, o);
  optimizer_step(opt);
  // step 1: m_hat = g, v_hat = g^2 -> update lr * g / (|g| + eps) = lr * sign(g)
  EXPECT_NEAR(p.tensors[0].data()[0], 1.0 - 0.1, 1e-6);
  EXPECT_NEAR(p.tensors[0].data()[1], -2.0 + 0.1, 1e-6);
  // step 2 with g' = 2 g: m = 0.9*0.1*g... compute in double
  for (int i = 0; i < 2; ++i) p.tensors[0].grad_data()[i] *= 2;
  optimizer_step(opt);
  const double g1 = 0.5, g2 = 1.0;
  const double m = 0.9 * 0.1 * g1 + 0.1 * g2, v = 0.999 * 0.001 * g1 * g1 + 0.001 * g2 * g2;
  const double upd = 0.1 * (m / (1 - 0.81)) / (std::sqrt(v / (1 - 0.999 * 0.999)) + 1e-8);
  EXPECT_NEAR(p.tensors[0].data()[0], 0.9 - upd, 1e-6);
  EXPECT_EQ(opt.step, 2);
}

TEST(Optim, AdamWeightDecayCoupledAndDecoupled) {
  // w = 2, wd 0.5, lr 0.1. Coupled: g' = g + wd w, the first step lr sign(g') = 0.1. Decoupled
  // (AdamW): lr sign(g) (0 for g = 0) plus lr wd w = 0.1. They differ once g is not 0.
  for (const auto& [g, coupled_w, decoupled_w] : {std::tuple{0.0f, 1.9, 1.9}, std::tuple{0.3f, 1.9, 1.8}}) {
    for (const bool decoupled : {false, true}) {
      AdamOptions o;
      o.lr = 0.1;
      o.weight_decay = 0.5;
      o.decoupled_weight_decay = decoupled;
      NamedParams p = one_param({2.0f}, {g});
      Optimizer opt = adam_create(p, o);
      optimizer_step(opt);
      EXPECT_NEAR(p.tensors[0].data()[0], decoupled ? decoupled_w : coupled_w, 1e-6) << "g " << g << " decoupled " << decoupled;
    }
  }
  // SGD: lr (g + wd w) = 0.13
  SgdOptions s;
  s.lr = 0.1;
  s.weight_decay = 0.5;
  NamedParams r = one_param({2.0f}, {0.3f});
  Optimizer sgd = sgd_create(r, s);
  optimizer_step(sgd);
  EXPECT_NEAR(r.tensors[0].data()[0], 2.0 - 0.13, 1e-6);
}

TEST(Optim, AdamEpsIsAddedOutsideTheSquareRoot) {
  // A gradient of 1e-6 against eps 1e-8: lr g / (|g| + eps) = 0.099, where g / sqrt(g^2 + eps)
  // would be 0.0099.
  AdamOptions o;
  o.lr = 0.1;
  NamedParams p = one_param({1.0f}, {1e-6f});
  Optimizer opt = adam_create(p, o);
  optimizer_step(opt);
  EXPECT_NEAR(p.tensors[0].data()[0], 1.0 - 0.1 * (1e-6 / (1e-6 + 1e-8)), 1e-6);
}

TEST(Optim, StepTakesTheScheduledLrAndSkipsParametersWithoutGradient) {
  AdamOptions o;
  o.lr = 0.1;
  o.weight_decay = 0.5;
  o.decoupled_weight_decay = true;
  NamedParams p = one_param({1.0f}, {0.5f});
  Tensor frozen = Tensor::from_vector({1}, {3.0f}).set_requires_grad();  // no gradient buffer
  p.add("frozen", frozen);
  ASSERT_FALSE(frozen.has_grad());
  Optimizer opt = adam_create(p, o);
  optimizer_step(opt, 0.01);  // the schedule's lr, not the options'
  EXPECT_NEAR(p.tensors[0].data()[0], 1.0 - 0.01 - 0.01 * 0.5 * 1.0, 1e-6);
  EXPECT_EQ(frozen.data()[0], 3.0f);  // not decayed either
}

TEST(Optim, SgdMomentumMatchesTorchRecurrence) {
  SgdOptions o;
  o.lr = 0.1;
  o.momentum = 0.9;
  NamedParams p = one_param({1.0f}, {1.0f});
  Optimizer opt = sgd_create(p, o);
  optimizer_step(opt);  // buf = 1, w = 0.9
  optimizer_step(opt);  // buf = 1.9, w = 0.71
  EXPECT_NEAR(p.tensors[0].data()[0], 0.71, 1e-6);
  // Nesterov (torch): the step is g + momentum * buf, with buf updated first.
  o.nesterov = true;
  NamedParams q = one_param({1.0f}, {1.0f});
  Optimizer nes = sgd_create(q, o);
  optimizer_step(nes);  // buf = 1, step 1 + 0.9 = 1.9, w = 0.81
  EXPECT_NEAR(q.tensors[0].data()[0], 0.81, 1e-6);
  optimizer_step(nes);  // buf = 1.9, step 1 + 1.71 = 2.71, w = 0.539
  EXPECT_NEAR(q.tensors[0].data()[0], 0.539, 1e-6);
}

TEST(Optim, ExponentialLrAndValidation) {
  EXPECT_NEAR(exponential_lr(5e-4, 0.99, 10), 5e-4 * std::pow(0.99, 10), 1e-15);
  AdamOptions bad;
  bad.beta1 = 1.0;
  EXPECT_THROW(bad.validate(), Error);
  SgdOptions s;
  s.nesterov = true;
  EXPECT_THROW(s.validate(), Error);
  NamedParams p;
  p.add("frozen", Tensor::zeros({2}));
  EXPECT_THROW(adam_create(p, AdamOptions{}), Error);
}

TEST(Optim, ClipGradNormRescalesToMaxNorm) {
  NamedParams p = one_param({0, 0}, {3, 4});
  EXPECT_NEAR(clip_grad_norm(p, 1.0), 5.0, 1e-9);
  EXPECT_NEAR(p.tensors[0].grad().data()[0], 0.6, 1e-5);
  EXPECT_NEAR(p.tensors[0].grad().data()[1], 0.8, 1e-5);
  EXPECT_NEAR(clip_grad_norm(p, 10.0), 1.0, 1e-5);  // below the max: unchanged
  EXPECT_NEAR(p.tensors[0].grad().data()[1], 0.8, 1e-5);
  p.tensors[0].grad_data()[0] = NAN;
  EXPECT_THROW(clip_grad_norm(p, 1.0), Error);
}

TEST(Optim, AccumulatedMicroBatchesEqualOneBatch) {
  // mean loss over 8 rows == average of the mean losses of 2 micro-batches of 4 rows
  MLP m = mlp_init<float>({3, 4, 1}, 1);
  NamedParams p;
  mlp_params(m, "", p);
  Tensor x = Tensor::randn({8, 3}, 2);
  {
    Tape t;
    Tensor l = ag::mean_all(t, mlp_forward(t, m, x));
    ag::backward(t, l);
  }
  std::vector<std::vector<float>> full;
  for (auto& t : p.tensors) full.push_back(t.grad().to_vector());
  p.zero_grad();
  for (int k = 0; k < 2; ++k) {
    Tape t;
    Tensor xb = ag::slice(t, x, 0, 4 * k, 4 * k + 4);
    Tensor l = ag::mean_all(t, mlp_forward(t, m, xb));
    ag::backward(t, l);
  }
  scale_grads(p, 0.5f);
  for (size_t i = 0; i < p.size(); ++i)
    for (int64_t j = 0; j < p.tensors[i].numel(); ++j) EXPECT_NEAR(p.tensors[i].grad().data()[j], full[i][j], 1e-6);
}

TEST(Optim, AdamTrainsASmallRegression) {
  // y = 2 x0 - x1 + 0.5: a linear layer must fit it.
  Linear l = linear_init<float>(2, 1, 3);
  NamedParams p;
  linear_params(l, "", p);
  AdamOptions o;
  o.lr = 0.05;
  Optimizer opt = adam_create(p, o);
  Tensor x = Tensor::randn({64, 2}, 4);
  Tensor y = Tensor::empty({64, 1});
  for (int i = 0; i < 64; ++i) y.data()[i] = 2 * x.data()[2 * i] - x.data()[2 * i + 1] + 0.5f;
  double loss = 0;
  for (int it = 0; it < 400; ++it) {
    Tape t;
    Tensor d = ag::sub(t, linear_forward(t, l, x), y);
    Tensor lv = ag::mean_all(t, ag::mul(t, d, d));
    loss = lv.item();
    optimizer_zero_grad(opt);
    ag::backward(t, lv);
    optimizer_step(opt);
  }
  EXPECT_LT(loss, 1e-4);
  EXPECT_NEAR(l.weight.data()[0], 2.0, 1e-2);
  EXPECT_NEAR(l.bias.data()[0], 0.5, 1e-2);
}

// A NaN or inf lr turned every parameter with a gradient into NaN: refused, parameters and
// step count untouched. 0 stays allowed (a no-op on the weights).
TEST(Optim, NonFiniteLrIsRefusedAndLeavesTheParameters) {
  for (const OptimizerKind kind : {OptimizerKind::kAdam, OptimizerKind::kSgd}) {
    NamedParams p = one_param({1.0f, -2.0f}, {0.5f, 0.25f});
    Optimizer opt =
        kind == OptimizerKind::kAdam ? adam_create(p, AdamOptions{}) : sgd_create(p, SgdOptions{});
    for (const double lr : {double(NAN), double(INFINITY), -double(INFINITY)}) {
      std::string msg;
      try {
        optimizer_step(opt, lr);
      } catch (const Error& e) {
        msg = e.what();
      }
      EXPECT_NE(msg.find("optimizer_step: lr must be finite"), std::string::npos)
          << lr << ": " << msg;
    }
    EXPECT_EQ(p.tensors[0].data()[0], 1.0f);
    EXPECT_EQ(p.tensors[0].data()[1], -2.0f);
    EXPECT_EQ(opt.step, 0);
    optimizer_step(opt, 0.0);
    EXPECT_EQ(p.tensors[0].data()[0], 1.0f);
  }
  AdamOptions bad;
  bad.lr = INFINITY;
  EXPECT_THROW(bad.validate(), Error);
}

}  // namespace
}  // namespace cotreg::nn

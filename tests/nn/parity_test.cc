// Forward outputs and gradients against PyTorch dumps (tests/fixtures/gen_torch_nn.py), float32.
#include <gtest/gtest.h>

#include "autograd/ops.h"
#include "autograd/reference.h"
#include "nn/attention.h"
#include "nn/layers.h"

namespace cotreg::nn {
namespace {

using ag::Reference;
using ag::Tape;
using ag::Tensor;

constexpr double kRtol = 1e-5;  // relative to each tensor's largest magnitude

Reference load(const std::string& file) {
  return ag::reference_load(std::string(COTREG_SOURCE_DIR) + "/tests/fixtures/nn/" + file);
}
Tensor get(const Reference& r, const std::string& name, bool grad = false) {
  Tensor t = ag::reference_get(r, name).cast<float>();
  if (grad) t.set_requires_grad();
  return t;
}
void expect_matches(const Tensor& actual, const Reference& r, const std::string& name) {
  ag::CompareResult c = ag::compare_to_reference(actual, ag::reference_get(r, name), kRtol);
  EXPECT_TRUE(c.ok) << name << ": " << c.report;
}
void expect_grad_matches(const Tensor& t, const Reference& r, const std::string& name) {
  ASSERT_TRUE(t.has_grad()) << name;
  expect_matches(t.grad(), r, name);
}

TEST(Parity, LinearLeakyReluStackMatchesTorch) {
  Reference r = load("linear_stack.txt");
  MLP mlp;
  mlp.slope = 0.1f;
  mlp.final_activation = true;
  for (int i = 0; i < 3; ++i)
    mlp.layers.push_back(Linear{get(r, std::to_string(i) + ".weight", true), get(r, std::to_string(i) + ".bias", true)});
  Tape tape;
  Tensor x = get(r, "x", true);
  Tensor out = mlp_forward(tape, mlp, x);
  expect_matches(out, r, "out");
  ag::backward(tape, out, get(r, "dout"));
  expect_grad_matches(x, r, "dx");
  for (int i = 0; i < 3; ++i) {
    expect_grad_matches(mlp.layers[i].weight, r, "d" + std::to_string(i) + ".weight");
    expect_grad_matches(mlp.layers[i].bias, r, "d" + std::to_string(i) + ".bias");
  }
}

TEST(Parity, InstanceGroupLayerNormMatchTorch) {
  Reference r = load("norms.txt");
  for (const std::string kind : {"instance", "group", "layer"}) {
    Norm n = norm_init<float>(kind == "layer" ? NormKind::kLayer : kind == "group" ? NormKind::kGroup : NormKind::kInstance, 6,
                              true, 3);
    n.weight = get(r, kind + ".weight", true);
    n.bias = get(r, kind + ".bias", true);
    Tape tape;
    Tensor x = get(r, kind + ".x", true);
    Tensor out = norm_forward(tape, n, x);
    expect_matches(out, r, kind + ".out");
    ag::backward(tape, out, get(r, kind + ".dout"));
    expect_grad_matches(x, r, kind + ".dx");
    expect_grad_matches(n.weight, r, kind + ".dweight");
    expect_grad_matches(n.bias, r, kind + ".dbias");
  }
}

TEST(Parity, SoftmaxLogSoftmaxLogsumexpMatchTorch) {
  Reference r = load("softmax.txt");
  for (const std::string kind : {"softmax", "log_softmax", "logsumexp"}) {
    Tape tape;
    Tensor x = get(r, kind + ".x", true);
    Tensor out = kind == "softmax" ? ag::softmax(tape, x, -1) : kind == "log_softmax" ? ag::log_softmax(tape, x, -1)
                                                                                      : ag::logsumexp(tape, x, -1);
    expect_matches(out, r, kind + ".out");
    ag::backward(tape, out, get(r, kind + ".dout"));
    expect_grad_matches(x, r, kind + ".dx");
  }
}

void check_mha(const std::string& kind) {
  SCOPED_TRACE(kind);
  Reference r = load("mha_" + kind + ".txt");
  MultiHeadAttention m;
  m.heads = 4;
  m.in_proj_weight = get(r, "in_proj_weight", true);
  m.in_proj_bias = get(r, "in_proj_bias", true);
  m.out_proj_weight = get(r, "out_proj.weight", true);
  m.out_proj_bias = get(r, "out_proj.bias", true);
  Tensor x = get(r, "x", true);
  Tensor y = kind == "self" ? x : get(r, "y", true);
  std::unique_ptr<ag::Mask> mask;
  if (r.count("mask")) {
    const ag::TensorD& mf = ag::reference_get(r, "mask");
    std::vector<uint8_t> mv(mf.numel());
    for (int64_t i = 0; i < mf.numel(); ++i) mv[i] = mf.data()[i] != 0;
    mask = std::make_unique<ag::Mask>(ag::Mask::from_vector(mf.shape, mv));
  }
  Tape tape;
  Tensor out = mha_forward(tape, m, x, y, mask.get());
  expect_matches(out, r, "out");
  ag::backward(tape, out, get(r, "dout"));
  expect_grad_matches(x, r, "dx");
  if (kind != "self") expect_grad_matches(y, r, "dy");
  expect_grad_matches(m.in_proj_weight, r, "din_proj_weight");
  expect_grad_matches(m.in_proj_bias, r, "din_proj_bias");
  expect_grad_matches(m.out_proj_weight, r, "dout_proj.weight");
  expect_grad_matches(m.out_proj_bias, r, "dout_proj.bias");
}

TEST(Parity, SelfAttentionMatchesTorch) { check_mha("self"); }
TEST(Parity, CrossAttentionMatchesTorch) { check_mha("cross"); }
TEST(Parity, MaskedCrossAttentionMatchesTorch) { check_mha("cross_masked"); }

}  // namespace
}  // namespace cotreg::nn

#include "kpconv/blocks.h"

#include <gtest/gtest.h>

#include "autograd/ops/elementwise.h"
#include "autograd/ops/reduce.h"
#include "autograd/ops/shape.h"
#include "tests/kpconv/test_util.h"

namespace cotreg {
namespace {

NeighborTable table_from(const test::Fixture& fx, const std::string& name, int64_t shadow) {
  const auto& v = fx.at(name);
  const auto shape = fx.shapes.at(name);
  auto idx = std::make_shared<NeighborIndex>(shape.first, shape.second);
  for (int64_t i = 0; i < int64_t(v.size()); ++i) idx->data()[i] = int32_t(v[i]);
  return NeighborTable{idx, shadow};
}

ag::Tensor tensor_from(const test::Fixture& fx, const std::string& name, const ag::Shape& shape) {
  ag::Tensor t = ag::Tensor::from_vector(shape, test::cast<float>(fx.at(name)));
  return t;
}

// A chain simple -> resnetb -> resnetb_strided -> (nearest upsample, concat, unary) against the
// PyTorch transcription of CoFiNet's blocks in tests/fixtures/gen_kpconv_blocks.py: output and
// the gradient of every weight, float32.
TEST(KpconvBlocks, ChainMatchesTorchFixture) {
  const auto fx = test::read_fixture(std::string(COTREG_SOURCE_DIR) + "/tests/fixtures/kpconv/kpconv_blocks.txt");
  const int64_t n0 = fx.shapes.at("p0").first, n1 = fx.shapes.at("p1").first;
  Pyramid pyr;
  pyr.stages.resize(2);
  pyr.stages[0].points = tensor_from(fx, "p0", {n0, 3});
  pyr.stages[1].points = tensor_from(fx, "p1", {n1, 3});
  pyr.stages[0].neighbors = table_from(fx, "conv0", n0);
  pyr.stages[0].pools = table_from(fx, "pool0", n0);
  pyr.stages[0].upsamples = table_from(fx, "up0", n1);
  const ag::Tensor kp = tensor_from(fx, "kernel_points", {15, 3});
  const double sigma = fx.at("sigma")[0];

  PyramidOptions po;
  po.num_stages = 2;
  po.neighbor_limits = {38, 38};
  const KernelPoints unit = KernelPoints::Zero(15, 3);  // replaced by the fixture's points
  const NormConfig norm;
  EncoderBlock simple = encoder_block_make(BlockKind::kSimple, 0, 1, 16, unit, po, true, norm, false, 1);
  EncoderBlock resnet = encoder_block_make(BlockKind::kResnet, 0, 8, 16, unit, po, true, norm, false, 2);
  EncoderBlock strided = encoder_block_make(BlockKind::kResnetStrided, 0, 16, 16, unit, po, true, norm, false, 3);
  Unary dec = unary_make(32, 8, false, true, true, norm, 4);
  auto load = [&](ag::Tensor& t, const std::string& name) {
    t = tensor_from(fx, "w." + name, t.shape).set_requires_grad();
  };
  for (EncoderBlock* b : {&simple, &resnet, &strided}) {
    b->conv.kernel_points = kp;
    b->conv.options.sigma = sigma;
  }
  load(simple.conv.weights, "simple.conv");
  load(resnet.unary1.weight, "resnet.unary1");
  load(resnet.conv.weights, "resnet.conv");
  load(resnet.unary2.weight, "resnet.unary2");
  load(resnet.shortcut.weight, "resnet.shortcut");
  load(strided.unary1.weight, "strided.unary1");
  load(strided.conv.weights, "strided.conv");
  load(strided.unary2.weight, "strided.unary2");
  load(dec.weight, "decoder.unary");

  ag::Tape tape;
  ag::Tensor x = encoder_block_forward(tape, simple, pyr, ag::Tensor::full({n0, 1}, 1.f));
  const ag::Tensor skip0 = encoder_block_forward(tape, resnet, pyr, x);
  const ag::Tensor x1 = encoder_block_forward(tape, strided, pyr, skip0);
  ag::Tensor out = unary_forward(tape, dec, ag::concat(tape, {nearest_upsample(tape, x1, pyr, 0), skip0}, 1));
  const ag::Tensor G = tensor_from(fx, "G", out.shape);
  ag::Tensor loss = ag::sum_all(tape, ag::mul(tape, out, G));
  ag::backward(tape, loss);

  // Measured: output within 1e-6, weight gradients within 2.4e-6 (relative to their max).
  EXPECT_LT(test::max_rel_diff(x1.to_vector(), fx.at("x1")), 1e-5);
  EXPECT_LT(test::max_rel_diff(out.to_vector(), fx.at("out")), 1e-5);
  const std::vector<std::pair<std::string, ag::Tensor>> weights = {
      {"simple.conv", simple.conv.weights},     {"resnet.unary1", resnet.unary1.weight},
      {"resnet.conv", resnet.conv.weights},     {"resnet.unary2", resnet.unary2.weight},
      {"resnet.shortcut", resnet.shortcut.weight}, {"strided.unary1", strided.unary1.weight},
      {"strided.conv", strided.conv.weights},   {"strided.unary2", strided.unary2.weight},
      {"decoder.unary", dec.weight}};
  for (const auto& [name, w] : weights)
    EXPECT_LT(test::max_rel_diff(w.grad().to_vector(), fx.at("dw." + name)), 1e-5) << name;
}

}  // namespace
}  // namespace cotreg

#include "kpconv/backbone.h"

#include <gtest/gtest.h>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "autograd/ops/elementwise.h"
#include "autograd/ops/reduce.h"
#include "nn/checkpoint.h"
#include "tests/kpconv/test_util.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

BackboneConfig fast(BackboneConfig c) {
  c.kernel.num_candidates = 2;  // the disposition search is not what these tests check
  return c;
}

// A small pair (two 0.6 m patches) and a narrow backbone for it.
struct SmallSetup {
  Backbone model;
  Pyramid pyr;
  ag::Tensor ones;
  SmallSetup(NormKind norm = NormKind::kInstance) {
    BackboneConfig c = fast(BackboneConfig{});
    c.first_feats = 32, c.bottleneck = 24, c.out_feats = 8;
    c.pyramid.first_voxel = 0.03;
    c.norm.kind = norm;
    c.norm.groups = 4;
    model = backbone_make(c);
    auto cloud = [](int64_t n, uint32_t seed) {
      const auto v = test::surface_cloud<float>(n, 0.6, seed);
      return PointsF(Eigen::Map<const PointsF>(v.data(), n, 3));
    };
    pyr = kpconv_pyramid_build({cloud(500, 1), cloud(400, 2)}, c.pyramid);
    ones = ag::Tensor::full({pyr.stages[0].points.dim(0), 1}, 1.f);
  }
};

TEST(Backbone, CoFiNetWidths) {
  const Backbone m = backbone_make(fast(BackboneConfig::cofinet_3dmatch()));
  const std::vector<ag::Shape> conv = {{15, 1, 64},   {15, 32, 32},   {15, 32, 32},   {15, 64, 64},
                                       {15, 64, 64},  {15, 128, 128}, {15, 128, 128}, {15, 256, 256}};
  ASSERT_EQ(m.encoder.size(), conv.size());
  const std::vector<int64_t> outs = {64, 128, 128, 256, 256, 512, 512, 1024};
  for (size_t i = 0; i < conv.size(); ++i) {
    EXPECT_EQ(m.encoder[i].conv.weights.shape, conv[i]) << i;
    EXPECT_EQ(encoder_block_out_width(m.encoder[i]), outs[i]) << i;
    EXPECT_EQ(m.encoder[i].conv.kernel_points.shape, (ag::Shape{15, 3}));
  }
  EXPECT_EQ(m.bottleneck.weight.shape, (ag::Shape{256, 1024}));
  EXPECT_TRUE(m.bottleneck.bias.defined());
  ASSERT_EQ(m.decoder.size(), 3u);
  EXPECT_EQ(m.decoder[0].weight.shape, (ag::Shape{128, 768}));
  EXPECT_EQ(m.decoder[1].weight.shape, (ag::Shape{64, 384}));
  EXPECT_EQ(m.decoder[2].weight.shape, (ag::Shape{32, 192}));
  EXPECT_FALSE(m.decoder[2].has_norm || m.decoder[2].activation);  // last_unary: Linear only
  EXPECT_FALSE(m.decoder[0].bias.defined());                       // CoFiNet Linear: no bias
  // Kernel sigma / radius per stage: 3DMatch stage 0: sigma 5 cm, shell ~0.66 x 6.25 cm.
  EXPECT_DOUBLE_EQ(m.encoder[0].conv.options.sigma, 0.05);
  EXPECT_DOUBLE_EQ(m.encoder[7].conv.options.sigma, 0.40);
  const auto kp = m.encoder[0].conv.kernel_points.to_vector();
  EXPECT_NEAR(std::sqrt(kp[3] * kp[3] + kp[4] * kp[4] + kp[5] * kp[5]), 0.66 * 0.0625, 0.005);
  // Half-width CPU config: one call.
  const Backbone h = backbone_make(fast(BackboneConfig::cpu_half_5cm()));
  EXPECT_EQ(h.encoder[7].conv.weights.shape, (ag::Shape{15, 128, 128}));
  EXPECT_DOUBLE_EQ(h.config.pyramid.first_voxel, 0.05);
  EXPECT_LT(backbone_parameter_count(h), backbone_parameter_count(m) / 3);
}

// Each block convolves at the radius and sigma of the stage it reads (a strided block reads
// stage s and writes s + 1: stage s's, as CoFiNet's block_decider), the kernel shell at ~0.66 r.
TEST(Backbone, EveryBlockUsesTheRadiusAndSigmaOfTheStageItReads) {
  const Backbone m = backbone_make(fast(BackboneConfig::cofinet_3dmatch()));
  int strided = 0;
  for (size_t i = 0; i < m.encoder.size(); ++i) {
    const EncoderBlock& b = m.encoder[i];
    strided += b.kind == BlockKind::kResnetStrided;
    EXPECT_DOUBLE_EQ(b.conv.options.sigma, m.config.pyramid.sigma(b.stage)) << i;
    const auto kp = b.conv.kernel_points.to_vector();
    double shell = 0;
    for (size_t k = 1; k < kp.size() / 3; ++k)
      shell += std::sqrt(kp[3 * k] * kp[3 * k] + kp[3 * k + 1] * kp[3 * k + 1] + kp[3 * k + 2] * kp[3 * k + 2]);
    shell /= double(kp.size() / 3 - 1);
    EXPECT_NEAR(shell, 0.66 * m.config.pyramid.radius(b.stage), 0.1 * m.config.pyramid.radius(b.stage)) << i;
  }
  EXPECT_EQ(strided, 3);
}

// The decoder's input is [upsampled coarse | skip]: zeroing the skip features, or the decoder
// weights' last columns (the skip part), must give the same output.
TEST(Backbone, DecoderConcatenatesTheUpsampledFeaturesBeforeTheSkip) {
  SmallSetup s;
  ag::Tape t1;
  const BackboneEncoding enc = backbone_encode(t1, s.model, s.pyr, s.ones);
  const int S = int(enc.stage_feats.size());
  std::vector<ag::Tensor> zero_skips = enc.stage_feats;
  for (int k = 0; k + 1 < S; ++k) zero_skips[k] = ag::Tensor::zeros(enc.stage_feats[k].shape);
  Backbone cut = s.model;
  for (size_t i = 0; i < cut.decoder.size(); ++i) {
    ag::Tensor w = s.model.decoder[i].weight.clone();
    const int64_t out = w.dim(0), in = w.dim(1), skip = enc.stage_feats[S - 2 - int(i)].dim(1);
    ASSERT_LT(skip, in);
    for (int64_t r = 0; r < out; ++r)
      for (int64_t c = in - skip; c < in; ++c) w.data()[r * in + c] = 0;
    cut.decoder[i].weight = w;
  }
  // On the encoder's tape: enc's tensors require grad, and a tape refuses inputs recorded on
  // another.
  const std::vector<float> a =
      backbone_decode(t1, s.model, s.pyr, enc.coarse, zero_skips).to_vector();
  const std::vector<float> b =
      backbone_decode(t1, cut, s.pyr, enc.coarse, enc.stage_feats).to_vector();
  const std::vector<float> full =
      backbone_decode(t1, s.model, s.pyr, enc.coarse, enc.stage_feats).to_vector();
  ASSERT_EQ(a.size(), b.size());
  float diff = 0, skip_effect = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    diff = std::max(diff, std::abs(a[i] - b[i]));
    skip_effect = std::max(skip_effect, std::abs(a[i] - full[i]));
  }
  EXPECT_LT(diff, 1e-5f);
  EXPECT_GT(skip_effect, 1e-2f);  // the skip features do reach the output
}

// Every listed parameter gets a non-zero gradient; returns how many there are.
size_t expect_gradients_reach_every_parameter(const SmallSetup& s, const BackboneOutput& out, ag::Tape& tape) {
  ag::Tensor G = ag::Tensor::randn(out.point_feats.shape, 3);
  ag::Tensor loss = ag::sum_all(tape, ag::mul(tape, out.point_feats, G));
  ag::backward(tape, loss);
  const auto params = backbone_parameters(s.model);
  for (const auto& [name, t] : params) {
    EXPECT_TRUE(t.has_grad()) << name;
    if (!t.has_grad()) continue;
    const auto g = t.grad().to_vector();
    double norm = 0;
    for (float v : g) norm += double(v) * v;
    EXPECT_GT(norm, 0) << name;
  }
  return params.size();
}

TEST(Backbone, ForwardShapesAndGradientsReachEveryParameter) {
  SmallSetup s;
  ag::Tape tape;
  BackboneOutput out = backbone_forward(tape, s.model, s.pyr, s.ones);
  const auto& st = s.pyr.stages;
  EXPECT_EQ(out.point_feats.shape, (ag::Shape{st[0].points.dim(0), 8}));
  EXPECT_EQ(out.superpoint_feats.shape, (ag::Shape{st[3].points.dim(0), 24}));
  EXPECT_EQ(out.superpoints.shape, (ag::Shape{st[3].points.dim(0), 3}));
  ASSERT_EQ(out.stage_feats.size(), 4u);
  for (int k = 0; k < 4; ++k)
    EXPECT_EQ(out.stage_feats[k].shape, (ag::Shape{st[k].points.dim(0), int64_t(32) << k}));
  expect_gradients_reach_every_parameter(s, out, tape);
  for (const auto& [name, t] : backbone_buffers(s.model)) EXPECT_FALSE(t.requires_grad()) << name;
}

// With unary2 zeroed the main path is norm(0) = 0, so a strided block without shortcut unary
// returns LeakyReLU(max-pool of its input): the shortcut really is the pool max.
TEST(Backbone, StridedBlockShortcutIsMaxPool) {
  SmallSetup s;
  EncoderBlock b = s.model.encoder[2];  // resnetb_strided 32 -> 32 at stage 0
  ASSERT_EQ(b.kind, BlockKind::kResnetStrided);
  ASSERT_FALSE(b.has_shortcut);
  b.unary2.weight = ag::Tensor::zeros(b.unary2.weight.shape);
  const int64_t n0 = s.pyr.stages[0].points.dim(0);
  ag::Tensor x = ag::Tensor::randn({n0, 32}, 5);
  ag::Tape tape;
  const auto y = encoder_block_forward(tape, b, s.pyr, x).to_vector();
  const NeighborTable& pools = s.pyr.stages[0].pools;
  ASSERT_EQ(int64_t(y.size()), pools.rows() * 32);
  const auto xv = x.to_vector();
  for (int64_t q = 0; q < pools.rows(); ++q)
    for (int c = 0; c < 32; ++c) {
      float m = 0;  // the shadow row is zero
      bool first = true;
      for (int64_t h = 0; h < pools.cols(); ++h) {
        const int32_t j = (*pools.index)(q, h);
        const float v = j < n0 ? xv[j * 32 + c] : 0.f;
        if (first || v > m) m = v, first = false;
      }
      ASSERT_NEAR(y[q * 32 + c], m > 0 ? m : 0.1f * m, 1e-6) << q << "," << c;
    }
}

TEST(Backbone, IdenticalForOneAndTwoThreads) {
#ifdef COTREG_HAVE_OPENMP
  SmallSetup s;
  auto run = [&](int threads) {
    omp_set_num_threads(threads);
    for (auto& [n, t] : backbone_parameters(s.model)) t.zero_grad();
    ag::Tape tape;
    BackboneOutput out = backbone_forward(tape, s.model, s.pyr, s.ones);
    ag::Tensor loss = ag::sum_all(tape, ag::mul(tape, out.point_feats, ag::Tensor::randn(out.point_feats.shape, 3)));
    ag::backward(tape, loss);
    std::vector<std::vector<float>> r = {out.point_feats.to_vector(), out.superpoint_feats.to_vector()};
    for (auto& [n, t] : backbone_parameters(s.model)) r.push_back(t.grad().to_vector());
    return r;
  };
  const int saved = omp_get_max_threads();
  const auto a = run(1), b = run(2);
  omp_set_num_threads(saved);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]) << "tensor " << i;
#else
  GTEST_SKIP() << "built without OpenMP: thread-count determinism cannot be exercised";
#endif
}

// GroupNorm's affine weights are parameters like any other: listed (so trained, checkpointed and
// saved) and reached by the gradient; the instance-norm backbone has none of them.
TEST(Backbone, GroupNormOptionRunsAndValidatesGroups) {
  SmallSetup s(NormKind::kGroup);
  ag::Tape tape;
  const BackboneOutput out = backbone_forward(tape, s.model, s.pyr, s.ones);
  EXPECT_EQ(out.point_feats.dim(1), 8);
  EXPECT_TRUE(s.model.encoder[0].conv_norm.weight.defined());
  const size_t n_group = expect_gradients_reach_every_parameter(s, out, tape);
  size_t norms = 0;
  for (const auto& [name, t] : backbone_parameters(s.model))
    norms += name.find("norm.weight") != std::string::npos || name.find("norm.bias") != std::string::npos;
  EXPECT_GT(norms, 0u);
  // every norm's weight is listed with its bias
  const auto group_params = backbone_parameters(s.model);
  for (const auto& [name, t] : group_params) {
    const size_t at = name.rfind("norm.weight");
    if (at == std::string::npos) continue;
    const std::string bias = name.substr(0, at) + "norm.bias";
    size_t found = 0;
    for (const auto& [other, u] : group_params) found += other == bias;
    EXPECT_EQ(found, 1u) << bias;
  }
  SmallSetup plain;
  EXPECT_EQ(backbone_parameters(plain.model).size() + norms, n_group);
  BackboneConfig c = fast(BackboneConfig{});
  c.norm.kind = NormKind::kGroup;
  c.norm.groups = 48;  // 128 / 4 = 32 is not divisible by 48
  EXPECT_THROW(backbone_make(c), Error);
}

// Kernel points travel with the weights: a model built from another seed (other kernels, other
// weights) restored from a checkpoint reproduces the first model's output exactly.
TEST(Backbone, CheckpointRestoresKernelPointsAndWeights) {
  SmallSetup a;
  BackboneConfig c = a.model.config;
  c.seed = 99;
  Backbone b = backbone_make(c);
  ASSERT_NE(a.model.encoder[1].conv.kernel_points.to_vector(), b.encoder[1].conv.kernel_points.to_vector());
  const test::TempDir dir("kpconv_backbone");
  const std::string path = dir.file("kpconv_backbone.ckpt");
  nn::checkpoint_save(path, nn::checkpoint_capture(backbone_named_params(a.model, true), nullptr, 0, 0, "", ""));
  nn::NamedParams pb = backbone_named_params(b, true);
  nn::checkpoint_restore(nn::checkpoint_load(path), pb, nullptr);
  EXPECT_EQ(a.model.encoder[1].conv.kernel_points.to_vector(), b.encoder[1].conv.kernel_points.to_vector());
  ag::Tape t1, t2;
  EXPECT_EQ(backbone_forward(t1, a.model, a.pyr, a.ones).point_feats.to_vector(),
            backbone_forward(t2, b, a.pyr, a.ones).point_feats.to_vector());
  // Without the buffers the restore would leave b's own kernels: the names must be there.
  EXPECT_EQ(backbone_named_params(a.model, true).size(),
            backbone_named_params(a.model, false).size() + a.model.encoder.size());
}

TEST(Backbone, RejectsPyramidWithWrongStageCount) {
  SmallSetup s;
  Pyramid p = s.pyr;
  p.stages.pop_back();
  ag::Tape tape;
  EXPECT_THROW(backbone_forward(tape, s.model, p, s.ones), Error);
}

// decoder_in (the width of the coarse features after attention, e.g. bottleneck + 1) sets the
// first decoder layer's input: decoder_in + the skip width, not bottleneck + the skip width.
TEST(Backbone, DecoderInSetsTheFirstDecoderLayersInputWidth) {
  BackboneConfig c = fast(BackboneConfig::cofinet_3dmatch());
  c.decoder_in = c.bottleneck + 1;
  const Backbone m = backbone_make(c);
  const int64_t skip = c.first_feats << (c.pyramid.num_stages - 2);
  EXPECT_EQ(m.decoder[0].weight.shape, (ag::Shape{128, c.bottleneck + 1 + skip}));
  EXPECT_EQ(m.decoder[1].weight.shape, (ag::Shape{64, 384}));  // the later layers as without it
}

// CoFiNet's decoder: every unary but the last is Linear + norm + LeakyReLU.
TEST(Backbone, InnerDecoderLayersHaveNormAndActivation) {
  const Backbone m = backbone_make(fast(BackboneConfig::cofinet_3dmatch()));
  ASSERT_EQ(m.decoder.size(), 3u);
  for (size_t i = 0; i + 1 < m.decoder.size(); ++i) {
    EXPECT_TRUE(m.decoder[i].has_norm) << i;
    EXPECT_TRUE(m.decoder[i].activation) << i;
  }
}

TEST(Backbone, RejectsASingleStagePyramid) {
  BackboneConfig c = fast(BackboneConfig{});
  c.pyramid.num_stages = 1;
  c.pyramid.neighbor_limits.resize(1);
  EXPECT_NO_THROW(c.pyramid.validate());
  EXPECT_THROW(backbone_make(c), Error);
}

}  // namespace
}  // namespace cotreg

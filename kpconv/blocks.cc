#include "kpconv/blocks.h"

#include <cmath>

#include "autograd/ops/elementwise.h"
#include "autograd/ops/index.h"
#include "autograd/ops/matmul.h"
#include "autograd/ops/norm.h"
#include "kpconv/max_pool.h"

namespace cotreg {

namespace {
constexpr float kSlope = 0.1f;  // LeakyReLU slope of every backbone block (all three peers)
}

Norm norm_make(const NormConfig& config, int64_t channels) {
  COTREG_CHECK(config.eps > 0, "norm: eps must be > 0");
  Norm n;
  n.config = config;
  if (config.kind == NormKind::kGroup) {
    COTREG_CHECK(config.groups >= 1 && channels % config.groups == 0,
                 "norm: GroupNorm with " << config.groups << " groups needs a width divisible by it, got " << channels);
    n.weight = ag::Tensor::full({channels}, 1.f).set_requires_grad();
    n.bias = ag::Tensor::zeros({channels}).set_requires_grad();
  }
  return n;
}

ag::Tensor norm_forward(ag::Tape& tape, const Norm& norm, const ag::Tensor& x) {
  if (norm.config.kind == NormKind::kGroup)
    return ag::group_norm(tape, x, norm.config.groups, norm.weight, norm.bias, float(norm.config.eps));
  return ag::instance_norm(tape, x, ag::Tensor{}, ag::Tensor{}, float(norm.config.eps));
}

Unary unary_make(int64_t in, int64_t out, bool bias, bool norm, bool activation,
                 const NormConfig& norm_config, uint64_t seed) {
  COTREG_CHECK(in >= 1 && out >= 1, "unary: widths must be >= 1, got " << in << " -> " << out);
  Unary u;
  const float b = 1.f / std::sqrt(float(in));
  u.weight = ag::Tensor::uniform({out, in}, seed, -b, b).set_requires_grad();
  if (bias) u.bias = ag::Tensor::uniform({out}, seed + 1, -b, b).set_requires_grad();
  u.has_norm = norm;
  if (norm) u.norm = norm_make(norm_config, out);
  u.activation = activation;
  return u;
}

ag::Tensor unary_forward(ag::Tape& tape, const Unary& u, const ag::Tensor& x) {
  ag::Tensor y = ag::linear(tape, x, u.weight, u.bias);
  if (u.has_norm) y = norm_forward(tape, u.norm, y);
  if (u.activation) y = ag::leaky_relu(tape, y, kSlope);
  return y;
}

KpconvLayer kpconv_layer_make(const KernelPoints& unit, int64_t in, int64_t out, double radius,
                              double sigma, bool normalize, uint64_t seed) {
  KpconvLayer l;
  const KernelPoints kp = kpconv_layer_kernel_points(unit, radius, seed);
  std::vector<float> v(kp.size());
  for (Eigen::Index i = 0; i < kp.size(); ++i) v[i] = float(kp.data()[i]);
  l.kernel_points = ag::Tensor::from_vector({kp.rows(), 3}, v);
  const float b = 1.f / std::sqrt(float(in * out));
  l.weights = ag::Tensor::uniform({kp.rows(), in, out}, seed + 1, -b, b).set_requires_grad();
  l.options.sigma = sigma;
  l.options.normalize = normalize;
  l.options.validate();
  return l;
}

EncoderBlock encoder_block_make(BlockKind kind, int stage, int64_t in, int64_t out,
                                const KernelPoints& unit, const PyramidOptions& pyramid,
                                bool kpconv_normalize, const NormConfig& norm, bool linear_bias,
                                uint64_t seed) {
  COTREG_CHECK(stage >= 0 && stage < pyramid.num_stages, "block: stage " << stage << " outside the pyramid");
  COTREG_CHECK(kind != BlockKind::kResnetStrided || stage + 1 < pyramid.num_stages,
               "block: a strided block needs a next stage (stage " << stage << ")");
  COTREG_CHECK(in >= 1 && out >= 4 && out % 4 == 0, "block: widths " << in << " -> " << out << " (out must be a multiple of 4)");
  EncoderBlock b;
  b.kind = kind, b.stage = stage, b.in = in, b.out = out;
  const double r = pyramid.radius(stage), sigma = pyramid.sigma(stage);
  if (kind == BlockKind::kSimple) {
    b.conv = kpconv_layer_make(unit, in, out / 2, r, sigma, kpconv_normalize, seed);
    b.conv_norm = norm_make(norm, out / 2);
    return b;
  }
  const int64_t mid = out / 4;
  b.has_unary1 = in != mid;
  if (b.has_unary1) b.unary1 = unary_make(in, mid, linear_bias, true, true, norm, seed + 10);
  b.conv = kpconv_layer_make(unit, mid, mid, r, sigma, kpconv_normalize, seed);
  b.conv_norm = norm_make(norm, mid);
  b.unary2 = unary_make(mid, out, linear_bias, true, false, norm, seed + 20);
  b.has_shortcut = in != out;
  if (b.has_shortcut) b.shortcut = unary_make(in, out, linear_bias, true, false, norm, seed + 30);
  return b;
}

int64_t encoder_block_out_width(const EncoderBlock& block) {
  return block.kind == BlockKind::kSimple ? block.out / 2 : block.out;
}

ag::Tensor encoder_block_forward(ag::Tape& tape, const EncoderBlock& block, const Pyramid& pyramid,
                                 const ag::Tensor& feats) {
  COTREG_CHECK(block.stage < int(pyramid.stages.size()), "block: pyramid has no stage " << block.stage);
  const PyramidStage& st = pyramid.stages[block.stage];
  COTREG_CHECK(feats.ndim() == 2 && feats.dim(0) == st.points.dim(0) && feats.dim(1) == block.in,
               "block: feats " << ag::shape_str(feats.shape) << " for stage " << block.stage << " with "
                               << st.points.dim(0) << " points and width " << block.in);
  const bool strided = block.kind == BlockKind::kResnetStrided;
  const ag::Tensor& queries = strided ? pyramid.stages[block.stage + 1].points : st.points;
  const NeighborTable& table = strided ? st.pools : st.neighbors;
  auto conv = [&](const ag::Tensor& x) {
    ag::Tensor y = kpconv(tape, x, block.conv.weights, queries, st.points, table,
                          block.conv.kernel_points, block.conv.options);
    return ag::leaky_relu(tape, norm_forward(tape, block.conv_norm, y), kSlope);
  };
  if (block.kind == BlockKind::kSimple) return conv(feats);
  ag::Tensor x = block.has_unary1 ? unary_forward(tape, block.unary1, feats) : feats;
  x = unary_forward(tape, block.unary2, conv(x));
  ag::Tensor sc = strided ? kpconv_max_pool(tape, feats, table) : feats;
  if (block.has_shortcut) sc = unary_forward(tape, block.shortcut, sc);
  return ag::leaky_relu(tape, ag::add(tape, x, sc), kSlope);
}

ag::Tensor nearest_upsample(ag::Tape& tape, const ag::Tensor& coarse, const Pyramid& pyramid, int s) {
  COTREG_CHECK(s >= 0 && s + 1 < int(pyramid.stages.size()), "nearest_upsample: no stage " << s + 1);
  const NeighborTable& up = pyramid.stages[s].upsamples;
  COTREG_CHECK(coarse.ndim() == 2 && coarse.dim(0) == up.num_supports,
               "nearest_upsample: coarse feats " << ag::shape_str(coarse.shape) << " for "
                                                 << up.num_supports << " stage-" << s + 1 << " points");
  std::vector<int64_t> idx(up.rows());
  for (int64_t q = 0; q < up.rows(); ++q) idx[q] = (*up.index)(q, 0);
  return ag::index_select(tape, coarse, ag::Index::from_vector({up.rows()}, std::move(idx)), up.num_supports);
}

void unary_tensors(const Unary& u, const std::string& prefix,
                   std::vector<std::pair<std::string, ag::Tensor>>* params) {
  params->push_back({prefix + ".weight", u.weight});
  if (u.bias.defined()) params->push_back({prefix + ".bias", u.bias});
  if (u.has_norm && u.norm.weight.defined()) {
    params->push_back({prefix + ".norm.weight", u.norm.weight});
    params->push_back({prefix + ".norm.bias", u.norm.bias});
  }
}

void encoder_block_tensors(const EncoderBlock& block, const std::string& prefix,
                           std::vector<std::pair<std::string, ag::Tensor>>* params,
                           std::vector<std::pair<std::string, ag::Tensor>>* buffers) {
  params->push_back({prefix + ".conv.weights", block.conv.weights});
  buffers->push_back({prefix + ".conv.kernel_points", block.conv.kernel_points});
  if (block.conv_norm.weight.defined()) {
    params->push_back({prefix + ".conv_norm.weight", block.conv_norm.weight});
    params->push_back({prefix + ".conv_norm.bias", block.conv_norm.bias});
  }
  if (block.has_unary1) unary_tensors(block.unary1, prefix + ".unary1", params);
  if (block.kind != BlockKind::kSimple) unary_tensors(block.unary2, prefix + ".unary2", params);
  if (block.has_shortcut) unary_tensors(block.shortcut, prefix + ".shortcut", params);
}

}  // namespace cotreg

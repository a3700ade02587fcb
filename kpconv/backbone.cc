#include "kpconv/backbone.h"

#include "autograd/ops/matmul.h"
#include "autograd/ops/shape.h"

namespace cotreg {

void BackboneConfig::validate() const {
  pyramid.validate();
  kernel.validate();
  COTREG_CHECK(in_feats >= 1, "backbone: in_feats must be >= 1");
  COTREG_CHECK(first_feats >= 8 && first_feats % 8 == 0,
               "backbone: first_feats must be a positive multiple of 8, got " << first_feats);
  COTREG_CHECK(bottleneck >= 1 && out_feats >= 1 && decoder_in >= 0, "backbone: bad widths");
  COTREG_CHECK(pyramid.num_stages >= 2, "backbone: needs at least 2 stages");
  if (norm.kind == NormKind::kGroup) {
    // Every normalised width is F 2^s / 4 or a multiple of it, and F / 2.
    COTREG_CHECK((first_feats / 4) % norm.groups == 0,
                 "backbone: GroupNorm(" << norm.groups << ") needs first_feats / 4 divisible by it");
  }
}

BackboneConfig BackboneConfig::cofinet_3dmatch() { return BackboneConfig{}; }

BackboneConfig BackboneConfig::cpu_half_5cm() {
  BackboneConfig c;
  c.first_feats = 64;
  c.bottleneck = 128;
  c.pyramid.first_voxel = 0.05;
  return c;
}

Backbone backbone_make(const BackboneConfig& config, KernelInit init) {
  config.validate();
  Backbone m;
  m.config = config;
  if (init == KernelInit::kDraw) m.unit_kernel = kpconv_kernel_disposition(config.kernel).points;
  const KernelPoints unit =
      init == KernelInit::kDraw ? m.unit_kernel : KernelPoints::Zero(config.kernel.num_points, 3);
  const int S = config.pyramid.num_stages;
  const int64_t F = config.first_feats;
  uint64_t seed = config.seed * 1000003ull + 17;
  auto next_seed = [&seed]() { return seed += 101; };
  auto block = [&](BlockKind kind, int stage, int64_t in, int64_t out) {
    m.encoder.push_back(encoder_block_make(kind, stage, in, out, unit, config.pyramid,
                                           config.kpconv_normalize, config.norm,
                                           config.linear_bias, next_seed()));
  };
  block(BlockKind::kSimple, 0, config.in_feats, F);
  block(BlockKind::kResnet, 0, F / 2, F);
  for (int s = 1; s < S; ++s) {
    const int64_t w = F << (s - 1);
    block(BlockKind::kResnetStrided, s - 1, w, w);
    block(BlockKind::kResnet, s, w, 2 * w);
  }
  m.bottleneck = unary_make(F << (S - 1), config.bottleneck, /*bias=*/true, false, false, config.norm, next_seed());
  int64_t prev = config.decoder_in > 0 ? config.decoder_in : config.bottleneck;
  for (int s = S - 2; s >= 0; --s) {
    const int64_t in = prev + (F << s);
    const bool last = s == 0;
    const int64_t out = last ? config.out_feats : (F << s) / 4;
    m.decoder.push_back(unary_make(in, out, config.linear_bias, !last, !last, config.norm, next_seed()));
    prev = out;
  }
  return m;
}

std::vector<std::pair<std::string, ag::Tensor>> backbone_parameters(const Backbone& model) {
  std::vector<std::pair<std::string, ag::Tensor>> p, b;
  for (size_t i = 0; i < model.encoder.size(); ++i)
    encoder_block_tensors(model.encoder[i], "encoder." + std::to_string(i), &p, &b);
  unary_tensors(model.bottleneck, "bottleneck", &p);
  for (size_t i = 0; i < model.decoder.size(); ++i) unary_tensors(model.decoder[i], "decoder." + std::to_string(i), &p);
  return p;
}

std::vector<std::pair<std::string, ag::Tensor>> backbone_buffers(const Backbone& model) {
  std::vector<std::pair<std::string, ag::Tensor>> p, b;
  for (size_t i = 0; i < model.encoder.size(); ++i)
    encoder_block_tensors(model.encoder[i], "encoder." + std::to_string(i), &p, &b);
  return b;
}

int64_t backbone_parameter_count(const Backbone& model) {
  int64_t n = 0;
  for (const auto& [name, t] : backbone_parameters(model)) n += t.numel();
  return n;
}

nn::NamedParams backbone_named_params(const Backbone& model, bool with_buffers) {
  nn::NamedParams p;
  for (const auto& [name, t] : backbone_parameters(model)) p.add(name, t);
  if (with_buffers)
    for (const auto& [name, t] : backbone_buffers(model)) p.add(name, t);
  return p;
}

BackboneEncoding backbone_encode(ag::Tape& tape, const Backbone& model, const Pyramid& pyramid,
                                 const ag::Tensor& input) {
  const int S = model.config.pyramid.num_stages;
  COTREG_CHECK(int(pyramid.stages.size()) == S,
               "backbone: pyramid has " << pyramid.stages.size() << " stages, the model " << S);
  BackboneEncoding enc;
  ag::Tensor x = input;
  for (const EncoderBlock& b : model.encoder) {
    x = encoder_block_forward(tape, b, pyramid, x);
    if (b.kind == BlockKind::kResnet) enc.stage_feats.push_back(x);  // the last block of a stage
  }
  enc.coarse = unary_forward(tape, model.bottleneck, x);
  return enc;
}

ag::Tensor backbone_decode(ag::Tape& tape, const Backbone& model, const Pyramid& pyramid,
                           const ag::Tensor& coarse, const std::vector<ag::Tensor>& stage_feats) {
  const int S = model.config.pyramid.num_stages;
  COTREG_CHECK(int(stage_feats.size()) == S, "backbone_decode: " << stage_feats.size() << " stage features for " << S << " stages");
  ag::Tensor x = coarse;
  for (int s = S - 2, i = 0; s >= 0; --s, ++i) {
    x = ag::concat(tape, {nearest_upsample(tape, x, pyramid, s), stage_feats[s]}, 1);
    x = unary_forward(tape, model.decoder[i], x);
  }
  return x;
}

BackboneOutput backbone_forward(ag::Tape& tape, const Backbone& model, const Pyramid& pyramid,
                                const ag::Tensor& input) {
  BackboneEncoding enc = backbone_encode(tape, model, pyramid, input);
  BackboneOutput out;
  out.point_feats = backbone_decode(tape, model, pyramid, enc.coarse, enc.stage_feats);
  out.superpoints = pyramid.stages.back().points;
  out.superpoint_feats = enc.coarse;
  out.stage_feats = std::move(enc.stage_feats);
  return out;
}

}  // namespace cotreg

// The CoFiNet KPConv encoder-decoder (peer-spec §1.4-1.6), shared by both clouds of a pair:
//   stage 0:      simple(in -> F/2), resnetb(F/2 -> F)                         F = first_feats
//   stage s >= 1: resnetb_strided(F 2^(s-1) -> F 2^(s-1)), resnetb(-> F 2^s)
//   bottleneck:   Linear with bias (F 2^(S-1) -> bottleneck) at the coarsest stage (superpoints)
//   decoder, s = S-2 .. 0: nearest_upsample, concat with the encoder output of stage s, then
//                 unary(-> F 2^s / 4), or last_unary(-> out_feats) at stage 0.
// CoFiNet 3DMatch: F = 128 (1 -> 64 -> 128 | 256 | 512 | 1024 -> 256; decoder 768 -> 128,
// 384 -> 64, 192 -> 32). A smaller CPU configuration is one config change (cpu_half_5cm()).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "kpconv/blocks.h"
#include "nn/params.h"

namespace cotreg {

struct BackboneConfig {
  int64_t in_feats = 1;         // constant-one input feature (all peers)
  int64_t first_feats = 128;    // F: width of stage 0 (CoFiNet first_feats_dim)
  int64_t bottleneck = 256;     // superpoint feature width (CoFiNet gnn_feats_dim)
  int64_t out_feats = 32;       // per-point descriptor width (COTReg: 32)
  int64_t decoder_in = 0;       // width of the coarse features given to the decoder; 0 = bottleneck
                                // (set it when attention changes the width, e.g. Predator's 258)
  PyramidOptions pyramid;       // stages, voxel, conv radius, KP extent, neighbour limits
  bool kpconv_normalize = true; // CoFiNet/GeoTransformer neighbour-count normalisation
  NormConfig norm;              // InstanceNorm (CoFiNet) or GroupNorm(32) (GeoTransformer)
  bool linear_bias = false;     // CoFiNet/Predator: Linear without bias
  uint64_t seed = 0;            // weights and per-layer kernel rotations
  KernelDispositionOptions kernel;  // the unit disposition (seeded), shared by all layers
  void validate() const;

  static BackboneConfig cofinet_3dmatch();  // the paper's widths at 2.5 cm
  static BackboneConfig cpu_half_5cm();     // half widths (F = 64, bottleneck 128) at 5 cm
};

struct Backbone {
  BackboneConfig config;
  KernelPoints unit_kernel;            // the disposition the layer kernels were drawn from (empty: kForRestore)
  std::vector<EncoderBlock> encoder;   // 2 S blocks
  Unary bottleneck;                    // Linear + bias, no norm / activation
  std::vector<Unary> decoder;          // S - 1 blocks, decoder[i] at stage S - 2 - i
};

// How backbone_make fills the layers' kernel points. kDraw (a new model): run the seeded
// disposition optimisation (kernel_points.h, ~0.25 s for K = 15) and draw each layer's
// realisation from it. kForRestore: leave unit_kernel empty and draw the layers from a zero
// disposition, for a model whose kernel-point buffers a checkpoint overwrites next (model
// files always hold them; checkpoint_restore refuses a file that lacks any).
enum class KernelInit { kDraw, kForRestore };

Backbone backbone_make(const BackboneConfig& config, KernelInit init = KernelInit::kDraw);

// Trainable tensors and fixed buffers (kernel points), with stable names for checkpoints.
std::vector<std::pair<std::string, ag::Tensor>> backbone_parameters(const Backbone& model);
std::vector<std::pair<std::string, ag::Tensor>> backbone_buffers(const Backbone& model);
int64_t backbone_parameter_count(const Backbone& model);
// For nn/: the trainable tensors (what the optimiser updates) and, with buffers, the kernel
// points too (what a checkpoint must save and restore: they are never regenerated on load).
nn::NamedParams backbone_named_params(const Backbone& model, bool with_buffers);

struct BackboneEncoding {
  std::vector<ag::Tensor> stage_feats;  // (S): encoder output at each stage, (n_s, F 2^s)
  ag::Tensor coarse;                    // (n_{S-1}, bottleneck): superpoint features
};

struct BackboneOutput {
  std::vector<ag::Tensor> stage_feats;  // encoder outputs per stage
  ag::Tensor superpoints;               // (n_{S-1}, 3) coarsest-stage points (stacked clouds)
  ag::Tensor superpoint_feats;          // (n_{S-1}, bottleneck)
  ag::Tensor point_feats;               // (n_0, out_feats) per-point features
};

// input: (n_0, in_feats), usually ones. The pyramid must have config.pyramid.num_stages stages.
BackboneEncoding backbone_encode(ag::Tape& tape, const Backbone& model, const Pyramid& pyramid,
                                 const ag::Tensor& input);
// coarse: (n_{S-1}, decoder_in), e.g. encoding.coarse or features after attention.
ag::Tensor backbone_decode(ag::Tape& tape, const Backbone& model, const Pyramid& pyramid,
                           const ag::Tensor& coarse, const std::vector<ag::Tensor>& stage_feats);
BackboneOutput backbone_forward(ag::Tape& tape, const Backbone& model, const Pyramid& pyramid,
                                const ag::Tensor& input);

}  // namespace cotreg

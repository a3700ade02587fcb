// KPConv backbone blocks (CoFiNet model/KPConv/blocks, peer-spec §1.4), as plain structs of
// tensors plus free functions:
//   simple          KPConv(Cin -> out/2) -> Norm -> LeakyReLU(0.1)
//   resnetb         unary1 (Cin -> out/4; identity if Cin == out/4) -> KPConv(out/4 -> out/4)
//                   -> Norm -> LeakyReLU -> unary2 (out/4 -> out, Norm, no activation);
//                   shortcut = identity or Linear + Norm (no activation) if Cin != out;
//                   out = LeakyReLU(main + shortcut)
//   resnetb_strided the same with queries = next-stage points, neighbours = pools, and the
//                   shortcut max-pooled over the pool rows first
//   unary           Linear + Norm + LeakyReLU(0.1);  last_unary: Linear only
//   nearest_upsample feature of the nearest coarse point (upsample column 0; shadow -> 0)
// Norm: InstanceNorm over all stacked points, no affine (what CoFiNet runs: its BatchNormBlock
// builds nn.InstanceNorm1d), or GroupNorm(groups, C) with affine (GeoTransformer). Linear layers
// have no bias (CoFiNet) unless asked.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "autograd/tape.h"
#include "autograd/tensor.h"
#include "kpconv/kernel_points.h"
#include "kpconv/kpconv.h"
#include "kpconv/pyramid.h"

namespace cotreg {

enum class NormKind { kInstance, kGroup };

struct NormConfig {
  NormKind kind = NormKind::kInstance;
  int groups = 32;     // GroupNorm only; must divide every normalised width
  double eps = 1e-5;
};

struct Norm {
  NormConfig config;
  ag::Tensor weight, bias;  // (C) for GroupNorm; undefined for InstanceNorm (affine = False)
};

struct Unary {
  ag::Tensor weight;        // (out, in), torch.nn.Linear layout
  ag::Tensor bias;          // (out) or undefined
  bool has_norm = true;
  Norm norm;
  bool activation = true;   // LeakyReLU(0.1)
};

struct KpconvLayer {
  ag::Tensor weights;        // (K, Cin, Cout), trainable
  ag::Tensor kernel_points;  // (K, 3), fixed: part of the model, loaded from checkpoints
  KpconvOptions options;     // sigma, normalisation
};

enum class BlockKind { kSimple, kResnet, kResnetStrided };

struct EncoderBlock {
  BlockKind kind = BlockKind::kSimple;
  int stage = 0;               // pyramid stage of the supports
  int64_t in = 0, out = 0;     // feature widths
  KpconvLayer conv;
  Norm conv_norm;
  bool has_unary1 = false, has_shortcut = false;
  Unary unary1, unary2, shortcut;  // resnet blocks only
};

Norm norm_make(const NormConfig& config, int64_t channels);
ag::Tensor norm_forward(ag::Tape& tape, const Norm& norm, const ag::Tensor& x);  // x: (N, C)

// Weights ~ U(-1/sqrt(in), 1/sqrt(in)) (torch.nn.Linear's default), seeded.
Unary unary_make(int64_t in, int64_t out, bool bias, bool norm, bool activation,
                 const NormConfig& norm_config, uint64_t seed);
ag::Tensor unary_forward(ag::Tape& tape, const Unary& u, const ag::Tensor& x);  // (N, in) -> (N, out)

// Kernel points: the unit disposition rotated/jittered/scaled by `radius` (seeded); weights
// ~ U(-b, b), b = 1/sqrt(Cin * Cout) (torch's kaiming_uniform(a = sqrt 5) fan-in of (K, Cin, Cout)).
KpconvLayer kpconv_layer_make(const KernelPoints& unit, int64_t in, int64_t out, double radius,
                              double sigma, bool normalize, uint64_t seed);

// Widths follow CoFiNet: simple outputs out/2, resnet blocks output `out`.
EncoderBlock encoder_block_make(BlockKind kind, int stage, int64_t in, int64_t out,
                                const KernelPoints& unit, const PyramidOptions& pyramid,
                                bool kpconv_normalize, const NormConfig& norm, bool linear_bias,
                                uint64_t seed);
// feats: (n_stage, in) -> (n_stage, out') on the block's stage, or (n_{stage+1}, out) if strided.
ag::Tensor encoder_block_forward(ag::Tape& tape, const EncoderBlock& block, const Pyramid& pyramid,
                                 const ag::Tensor& feats);
int64_t encoder_block_out_width(const EncoderBlock& block);  // out/2 for simple, else out

// coarse: (n_{s+1}, C) -> (n_s, C): nearest stage-(s+1) point of each stage-s point.
ag::Tensor nearest_upsample(ag::Tape& tape, const ag::Tensor& coarse, const Pyramid& pyramid, int s);

// Named trainable tensors and fixed buffers of a block (prefix + "." + field).
void encoder_block_tensors(const EncoderBlock& block, const std::string& prefix,
                           std::vector<std::pair<std::string, ag::Tensor>>* params,
                           std::vector<std::pair<std::string, ag::Tensor>>* buffers);
void unary_tensors(const Unary& u, const std::string& prefix,
                   std::vector<std::pair<std::string, ag::Tensor>>* params);

}  // namespace cotreg

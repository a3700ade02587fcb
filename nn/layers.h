// Layers: plain structs holding parameters + free functions. Point-major features (N, C).
// `*_init` builds with seeded initialisers (requires_grad set), `*_forward` records on a tape,
// `*_params` appends the parameters under a name prefix.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "autograd/tape.h"
#include "nn/params.h"

namespace cotreg::nn {

// y = x W^T + b (torch.nn.Linear layout and default init: kaiming_uniform(a = sqrt(5)) for W,
// U(-1/sqrt(in), 1/sqrt(in)) for b). weight: (out, in), bias: (out) or undefined.
template <typename T>
struct LinearT {
  ag::TensorT<T> weight, bias;
  int64_t in_features() const { return weight.shape[1]; }
  int64_t out_features() const { return weight.shape[0]; }
};
template <typename T>
LinearT<T> linear_init(int64_t in, int64_t out, uint64_t seed, bool bias = true);
template <typename T>
ag::TensorT<T> linear_forward(ag::Tape& tape, const LinearT<T>& l, const ag::TensorT<T>& x);  // (N, in) -> (N, out)
template <typename T>
void linear_params(const LinearT<T>& l, const std::string& prefix, NamedParamsT<T>& out);

// Linear layers with LeakyReLU between them (and after the last if final_activation).
template <typename T>
struct MLPT {
  std::vector<LinearT<T>> layers;
  T slope = T(0.1);
  bool final_activation = false;
};
// dims = {in, hidden..., out}.
template <typename T>
MLPT<T> mlp_init(const std::vector<int64_t>& dims, uint64_t seed, T slope = T(0.1), bool final_activation = false);
template <typename T>
ag::TensorT<T> mlp_forward(ag::Tape& tape, const MLPT<T>& m, const ag::TensorT<T>& x);
template <typename T>
void mlp_params(const MLPT<T>& m, const std::string& prefix, NamedParamsT<T>& out);

// Norm layers (see autograd/ops/norm.h for the statistics). affine = false leaves weight/bias
// undefined (torch InstanceNorm1d default); otherwise weight = 1, bias = 0.
enum class NormKind { kLayer, kInstance, kGroup };
template <typename T>
struct NormT {
  NormKind kind = NormKind::kInstance;
  int64_t groups = 1;  // kGroup only
  T eps = T(1e-5);
  ag::TensorT<T> weight, bias;
};
template <typename T>
NormT<T> norm_init(NormKind kind, int64_t channels, bool affine, int64_t groups = 1, T eps = T(1e-5));
template <typename T>
ag::TensorT<T> norm_forward(ag::Tape& tape, const NormT<T>& n, const ag::TensorT<T>& x);
template <typename T>
void norm_params(const NormT<T>& n, const std::string& prefix, NamedParamsT<T>& out);

// The paper's g^l block ("linear, instance norm, LeakyReLU"): y = LeakyReLU(IN(x W^T + b)).
template <typename T>
struct GBlockT {
  LinearT<T> linear;
  NormT<T> norm;
  T slope = T(0.1);
};
template <typename T>
GBlockT<T> gblock_init(int64_t in, int64_t out, uint64_t seed, bool affine_norm = false, T slope = T(0.1));
template <typename T>
ag::TensorT<T> gblock_forward(ag::Tape& tape, const GBlockT<T>& g, const ag::TensorT<T>& x);
template <typename T>
void gblock_params(const GBlockT<T>& g, const std::string& prefix, NamedParamsT<T>& out);

// g^l as the paper words it, "three-layer FC: linear, instance norm, LeakyReLU": a stack of
// g-blocks, dims = {in, hidden..., out} (three blocks for {d, d, d, d}).
template <typename T>
std::vector<GBlockT<T>> gstack_init(const std::vector<int64_t>& dims, uint64_t seed, bool affine_norm = false,
                                    T slope = T(0.1));
template <typename T>
ag::TensorT<T> gstack_forward(ag::Tape& tape, const std::vector<GBlockT<T>>& g, const ag::TensorT<T>& x);
template <typename T>
void gstack_params(const std::vector<GBlockT<T>>& g, const std::string& prefix, NamedParamsT<T>& out);

using Linear = LinearT<float>;
using MLP = MLPT<float>;
using Norm = NormT<float>;
using GBlock = GBlockT<float>;

}  // namespace cotreg::nn

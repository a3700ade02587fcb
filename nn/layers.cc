#include "nn/layers.h"

#include <cmath>

#include "autograd/ops/elementwise.h"
#include "autograd/ops/matmul.h"
#include "autograd/ops/norm.h"
#include "nn/init.h"

namespace cotreg::nn {

template <typename T>
LinearT<T> linear_init(int64_t in, int64_t out, uint64_t seed, bool bias) {
  COTREG_CHECK(in > 0 && out > 0, "linear_init: sizes must be > 0, got " << in << " -> " << out);
  LinearT<T> l;
  l.weight = kaiming_uniform<T>({out, in}, in, seed_mix(seed, 0));
  l.weight.set_requires_grad();
  if (bias) {
    const double b = 1.0 / std::sqrt(static_cast<double>(in));
    l.bias = ag::TensorT<T>::uniform({out}, seed_mix(seed, 1), T(-b), T(b));
    l.bias.set_requires_grad();
  }
  return l;
}

template <typename T>
ag::TensorT<T> linear_forward(ag::Tape& tape, const LinearT<T>& l, const ag::TensorT<T>& x) {
  return ag::linear(tape, x, l.weight, l.bias);
}

template <typename T>
void linear_params(const LinearT<T>& l, const std::string& prefix, NamedParamsT<T>& out) {
  out.add(prefix + "weight", l.weight);
  if (l.bias.defined()) out.add(prefix + "bias", l.bias);
}

template <typename T>
MLPT<T> mlp_init(const std::vector<int64_t>& dims, uint64_t seed, T slope, bool final_activation) {
  COTREG_CHECK(dims.size() >= 2, "mlp_init: needs at least {in, out}");
  MLPT<T> m;
  m.slope = slope;
  m.final_activation = final_activation;
  for (size_t i = 0; i + 1 < dims.size(); ++i) m.layers.push_back(linear_init<T>(dims[i], dims[i + 1], seed_mix(seed, i)));
  return m;
}

template <typename T>
ag::TensorT<T> mlp_forward(ag::Tape& tape, const MLPT<T>& m, const ag::TensorT<T>& x) {
  ag::TensorT<T> h = x;
  for (size_t i = 0; i < m.layers.size(); ++i) {
    h = linear_forward(tape, m.layers[i], h);
    if (i + 1 < m.layers.size() || m.final_activation) h = ag::leaky_relu(tape, h, m.slope);
  }
  return h;
}

template <typename T>
void mlp_params(const MLPT<T>& m, const std::string& prefix, NamedParamsT<T>& out) {
  for (size_t i = 0; i < m.layers.size(); ++i) linear_params(m.layers[i], prefix + std::to_string(i) + ".", out);
}

template <typename T>
NormT<T> norm_init(NormKind kind, int64_t channels, bool affine, int64_t groups, T eps) {
  COTREG_CHECK(channels > 0, "norm_init: channels must be > 0");
  COTREG_CHECK(kind != NormKind::kGroup || (groups > 0 && channels % groups == 0),
               "norm_init: " << channels << " channels not divisible into " << groups << " groups");
  NormT<T> n;
  n.kind = kind;
  n.groups = groups;
  n.eps = eps;
  if (affine) {
    n.weight = ag::TensorT<T>::full({channels}, T(1));
    n.bias = ag::TensorT<T>::zeros({channels});
    n.weight.set_requires_grad();
    n.bias.set_requires_grad();
  }
  return n;
}

template <typename T>
ag::TensorT<T> norm_forward(ag::Tape& tape, const NormT<T>& n, const ag::TensorT<T>& x) {
  switch (n.kind) {
    case NormKind::kLayer: return ag::layer_norm(tape, x, n.weight, n.bias, n.eps);
    case NormKind::kInstance: return ag::instance_norm(tape, x, n.weight, n.bias, n.eps);
    default: return ag::group_norm(tape, x, n.groups, n.weight, n.bias, n.eps);
  }
}

template <typename T>
void norm_params(const NormT<T>& n, const std::string& prefix, NamedParamsT<T>& out) {
  if (!n.weight.defined()) return;
  out.add(prefix + "weight", n.weight);
  out.add(prefix + "bias", n.bias);
}

template <typename T>
GBlockT<T> gblock_init(int64_t in, int64_t out, uint64_t seed, bool affine_norm, T slope) {
  GBlockT<T> g;
  g.linear = linear_init<T>(in, out, seed);
  g.norm = norm_init<T>(NormKind::kInstance, out, affine_norm);
  g.slope = slope;
  return g;
}

template <typename T>
ag::TensorT<T> gblock_forward(ag::Tape& tape, const GBlockT<T>& g, const ag::TensorT<T>& x) {
  return ag::leaky_relu(tape, norm_forward(tape, g.norm, linear_forward(tape, g.linear, x)), g.slope);
}

template <typename T>
void gblock_params(const GBlockT<T>& g, const std::string& prefix, NamedParamsT<T>& out) {
  linear_params(g.linear, prefix + "linear.", out);
  norm_params(g.norm, prefix + "norm.", out);
}

template <typename T>
std::vector<GBlockT<T>> gstack_init(const std::vector<int64_t>& dims, uint64_t seed, bool affine_norm, T slope) {
  COTREG_CHECK(dims.size() >= 2, "gstack_init: needs at least {in, out}");
  std::vector<GBlockT<T>> g;
  for (size_t i = 0; i + 1 < dims.size(); ++i) g.push_back(gblock_init<T>(dims[i], dims[i + 1], seed_mix(seed, i), affine_norm, slope));
  return g;
}

template <typename T>
ag::TensorT<T> gstack_forward(ag::Tape& tape, const std::vector<GBlockT<T>>& g, const ag::TensorT<T>& x) {
  ag::TensorT<T> h = x;
  for (const auto& b : g) h = gblock_forward(tape, b, h);
  return h;
}

template <typename T>
void gstack_params(const std::vector<GBlockT<T>>& g, const std::string& prefix, NamedParamsT<T>& out) {
  for (size_t i = 0; i < g.size(); ++i) gblock_params(g[i], prefix + std::to_string(i) + ".", out);
}

#define COTREG_INSTANTIATE(T)                                                                              \
  template LinearT<T> linear_init<T>(int64_t, int64_t, uint64_t, bool);                                   \
  template ag::TensorT<T> linear_forward<T>(ag::Tape&, const LinearT<T>&, const ag::TensorT<T>&);         \
  template void linear_params<T>(const LinearT<T>&, const std::string&, NamedParamsT<T>&);                \
  template MLPT<T> mlp_init<T>(const std::vector<int64_t>&, uint64_t, T, bool);                           \
  template ag::TensorT<T> mlp_forward<T>(ag::Tape&, const MLPT<T>&, const ag::TensorT<T>&);               \
  template void mlp_params<T>(const MLPT<T>&, const std::string&, NamedParamsT<T>&);                      \
  template NormT<T> norm_init<T>(NormKind, int64_t, bool, int64_t, T);                                    \
  template ag::TensorT<T> norm_forward<T>(ag::Tape&, const NormT<T>&, const ag::TensorT<T>&);             \
  template void norm_params<T>(const NormT<T>&, const std::string&, NamedParamsT<T>&);                    \
  template GBlockT<T> gblock_init<T>(int64_t, int64_t, uint64_t, bool, T);                                \
  template ag::TensorT<T> gblock_forward<T>(ag::Tape&, const GBlockT<T>&, const ag::TensorT<T>&);         \
  template void gblock_params<T>(const GBlockT<T>&, const std::string&, NamedParamsT<T>&);                \
  template std::vector<GBlockT<T>> gstack_init<T>(const std::vector<int64_t>&, uint64_t, bool, T);        \
  template ag::TensorT<T> gstack_forward<T>(ag::Tape&, const std::vector<GBlockT<T>>&, const ag::TensorT<T>&); \
  template void gstack_params<T>(const std::vector<GBlockT<T>>&, const std::string&, NamedParamsT<T>&);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::nn

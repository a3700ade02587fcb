#include "autograd/ops/elementwise.h"

#include <array>
#include <cmath>

namespace cotreg::ag {

Shape broadcast_shape(const Shape& a, const Shape& b) {
  size_t n = std::max(a.size(), b.size());
  Shape out(n);
  for (size_t i = 0; i < n; ++i) {
    int64_t da = i < n - a.size() ? 1 : a[i - (n - a.size())];
    int64_t db = i < n - b.size() ? 1 : b[i - (n - b.size())];
    COTREG_CHECK(da == db || da == 1 || db == 1,
                 "broadcast: incompatible shapes " << shape_str(a) << " and " << shape_str(b));
    out[i] = da == 1 ? db : da;
  }
  return out;
}

namespace {

// Strides (in elements) of `s` broadcast to a 4-D `out` shape: 0 along stretched dims.
std::array<int64_t, 4> bcast_strides(const Shape& s, const Shape& out) {
  std::array<int64_t, 4> st{0, 0, 0, 0};
  int64_t stride = 1;
  for (int i = static_cast<int>(s.size()) - 1; i >= 0; --i) {
    int oi = 4 - (static_cast<int>(s.size()) - i);
    st[oi] = s[i] == 1 && out[i + out.size() - s.size()] != 1 ? 0 : stride;
    stride *= s[i];
  }
  return st;
}

std::array<int64_t, 4> pad4(const Shape& s) {
  std::array<int64_t, 4> d{1, 1, 1, 1};
  for (size_t i = 0; i < s.size(); ++i) d[4 - s.size() + i] = s[i];
  return d;
}

// Calls f(o, ia, ib) for every output flat index o with the matching input flat indices.
template <typename F>
void for_each_bcast(const Shape& out, const std::array<int64_t, 4>& sa, const std::array<int64_t, 4>& sb, F f) {
  auto d = pad4(out);
  int64_t o = 0;
  for (int64_t i0 = 0; i0 < d[0]; ++i0)
    for (int64_t i1 = 0; i1 < d[1]; ++i1)
      for (int64_t i2 = 0; i2 < d[2]; ++i2) {
        int64_t ba = i0 * sa[0] + i1 * sa[1] + i2 * sa[2];
        int64_t bb = i0 * sb[0] + i1 * sb[1] + i2 * sb[2];
        for (int64_t i3 = 0; i3 < d[3]; ++i3, ++o) f(o, ba + i3 * sa[3], bb + i3 * sb[3]);
      }
}

enum class Bin { kAdd, kSub, kMul, kDiv };

template <typename T>
TensorT<T> binary(Tape& tape, const TensorT<T>& a, const TensorT<T>& b, Bin kind, const char* name) {
  check_contiguous(a, name);
  check_contiguous(b, name);
  check_finite(a, name);
  check_finite(b, name);
  Shape os = broadcast_shape(a.shape, b.shape);
  TensorT<T> out = TensorT<T>::empty(os);
  const T* pa = a.data();
  const T* pb = b.data();
  T* po = out.data();
  const int64_t n = out.numel();
  auto apply = [kind](T x, T y) {
    switch (kind) {
      case Bin::kAdd: return x + y;
      case Bin::kSub: return x - y;
      case Bin::kMul: return x * y;
      default: return x / y;
    }
  };
  const bool same = a.shape == b.shape;
  if (same) {
#pragma omp parallel for if (n > 65536) schedule(static)
    for (int64_t i = 0; i < n; ++i) po[i] = apply(pa[i], pb[i]);
  } else {
    for_each_bcast(os, bcast_strides(a.shape, os), bcast_strides(b.shape, os),
                   [&](int64_t o, int64_t ia, int64_t ib) { po[o] = apply(pa[ia], pb[ib]); });
  }
  const bool vals = kind == Bin::kMul || kind == Bin::kDiv;  // add/sub need no input values
  tape.record(name, {a, b}, out, [a = vals ? a : a.grad_handle(), b = vals ? b : b.grad_handle(),
                                  out = out.grad_handle(), kind, same]() mutable {
    const T* g = out.grad_data();
    const T* pa = a.data();
    const T* pb = b.data();
    const bool ga = a.requires_grad(), gb = b.requires_grad();
    T* da = ga ? a.grad_data() : nullptr;
    T* db = gb ? b.grad_data() : nullptr;
    auto step = [&](int64_t o, int64_t ia, int64_t ib) {
      switch (kind) {
        case Bin::kAdd:
          if (ga) da[ia] += g[o];
          if (gb) db[ib] += g[o];
          break;
        case Bin::kSub:
          if (ga) da[ia] += g[o];
          if (gb) db[ib] -= g[o];
          break;
        case Bin::kMul:
          if (ga) da[ia] += g[o] * pb[ib];
          if (gb) db[ib] += g[o] * pa[ia];
          break;
        case Bin::kDiv:
          if (ga) da[ia] += g[o] / pb[ib];
          if (gb) db[ib] -= g[o] * pa[ia] / (pb[ib] * pb[ib]);
          break;
      }
    };
    const int64_t n = out.numel();
    if (same) {
#pragma omp parallel for if (n > 65536) schedule(static)
      for (int64_t i = 0; i < n; ++i) step(i, i, i);
    } else {
      // Serial: several outputs map to one input element; a fixed order keeps it deterministic.
      for_each_bcast(out.shape, bcast_strides(a.shape, out.shape), bcast_strides(b.shape, out.shape), step);
    }
  });
  return out;
}

// y = f(x) elementwise; backward dx += dy * df(x, y).
template <typename T, typename F, typename DF>
TensorT<T> unary(Tape& tape, const TensorT<T>& x, const char* name, F f, DF df) {
  check_contiguous(x, name);
  check_finite(x, name);
  TensorT<T> out = TensorT<T>::empty(x.shape);
  const T* __restrict px = x.data();
  T* __restrict po = out.data();
  const int64_t n = x.numel();
#pragma omp parallel for if (n > 65536) schedule(static)
  for (int64_t i = 0; i < n; ++i) po[i] = f(px[i]);
  tape.record(name, {x}, out, [x, out, df]() mutable {
    const T* __restrict g = out.grad_data();
    const T* __restrict px = x.data();
    const T* __restrict py = out.data();
    T* __restrict dx = x.grad_data();
    const int64_t n = x.numel();
#pragma omp parallel for if (n > 65536) schedule(static)
    for (int64_t i = 0; i < n; ++i) dx[i] += g[i] * df(px[i], py[i]);
  });
  return out;
}

}  // namespace

template <typename T> TensorT<T> add(Tape& t, const TensorT<T>& a, const TensorT<T>& b) { return binary(t, a, b, Bin::kAdd, "add"); }
template <typename T> TensorT<T> sub(Tape& t, const TensorT<T>& a, const TensorT<T>& b) { return binary(t, a, b, Bin::kSub, "sub"); }
template <typename T> TensorT<T> mul(Tape& t, const TensorT<T>& a, const TensorT<T>& b) { return binary(t, a, b, Bin::kMul, "mul"); }
template <typename T> TensorT<T> div(Tape& t, const TensorT<T>& a, const TensorT<T>& b) { return binary(t, a, b, Bin::kDiv, "div"); }

template <typename T>
TensorT<T> neg(Tape& t, const TensorT<T>& x) {
  return unary(t, x, "neg", [](T v) { return -v; }, [](T, T) { return T(-1); });
}
template <typename T>
TensorT<T> scale(Tape& t, const TensorT<T>& x, T s) {
  return unary(t, x, "scale", [s](T v) { return s * v; }, [s](T, T) { return s; });
}
template <typename T>
TensorT<T> add_scalar(Tape& t, const TensorT<T>& x, T s) {
  return unary(t, x, "add_scalar", [s](T v) { return v + s; }, [](T, T) { return T(1); });
}
template <typename T>
TensorT<T> exp(Tape& t, const TensorT<T>& x) {
  return unary(t, x, "exp", [](T v) { return std::exp(v); }, [](T, T y) { return y; });
}
template <typename T>
TensorT<T> log(Tape& t, const TensorT<T>& x) {
  return unary(t, x, "log", [](T v) { return std::log(v); }, [](T v, T) { return T(1) / v; });
}
template <typename T>
TensorT<T> sqrt(Tape& t, const TensorT<T>& x) {
  return unary(t, x, "sqrt", [](T v) { return std::sqrt(v); }, [](T, T y) { return T(0.5) / y; });
}
template <typename T>
TensorT<T> pow(Tape& t, const TensorT<T>& x, T p) {
  return unary(t, x, "pow", [p](T v) { return std::pow(v, p); },
               [p](T v, T) { return p == T(0) ? T(0) : p * std::pow(v, p - T(1)); });
}
template <typename T>
TensorT<T> abs(Tape& t, const TensorT<T>& x) {
  return unary(t, x, "abs", [](T v) { return std::abs(v); },
               [](T v, T) { return v > T(0) ? T(1) : (v < T(0) ? T(-1) : T(0)); });
}
template <typename T>
TensorT<T> clamp(Tape& t, const TensorT<T>& x, T lo, T hi) {
  COTREG_CHECK(lo <= hi, "clamp: lo " << lo << " > hi " << hi);
  return unary(t, x, "clamp", [lo, hi](T v) { return std::min(std::max(v, lo), hi); },
               [lo, hi](T v, T) { return v >= lo && v <= hi ? T(1) : T(0); });
}
// Branch-free forms so the loops vectorise (signs of activations are unpredictable).
template <typename T>
TensorT<T> relu(Tape& t, const TensorT<T>& x) {
  return unary(t, x, "relu", [](T v) { return std::max(v, T(0)); }, [](T v, T) { return T(v > T(0)); });
}
template <typename T>
TensorT<T> leaky_relu(Tape& t, const TensorT<T>& x, T slope) {
  return unary(t, x, "leaky_relu", [slope](T v) { return std::max(v, T(0)) + slope * std::min(v, T(0)); },
               [slope](T v, T) { return slope + (T(1) - slope) * T(v > T(0)); });
}
template <typename T>
TensorT<T> sigmoid(Tape& t, const TensorT<T>& x) {
  return unary(t, x, "sigmoid",
               [](T v) { return v >= T(0) ? T(1) / (T(1) + std::exp(-v)) : std::exp(v) / (T(1) + std::exp(v)); },
               [](T, T y) { return y * (T(1) - y); });
}
template <typename T>
TensorT<T> tanh(Tape& t, const TensorT<T>& x) {
  return unary(t, x, "tanh", [](T v) { return std::tanh(v); }, [](T, T y) { return T(1) - y * y; });
}
template <typename T>
TensorT<T> softplus(Tape& t, const TensorT<T>& x, T beta, T threshold) {
  COTREG_CHECK(beta > T(0), "softplus: beta must be > 0, got " << beta);
  return unary(t, x, "softplus",
               [beta, threshold](T v) {
                 T z = beta * v;
                 return z > threshold ? v : (std::max(z, T(0)) + std::log1p(std::exp(-std::abs(z)))) / beta;
               },
               [beta, threshold](T v, T) {
                 T z = beta * v;
                 if (z > threshold) return T(1);
                 return z >= T(0) ? T(1) / (T(1) + std::exp(-z)) : std::exp(z) / (T(1) + std::exp(z));
               });
}

#define COTREG_INSTANTIATE(T)                                                         \
  template TensorT<T> add<T>(Tape&, const TensorT<T>&, const TensorT<T>&);            \
  template TensorT<T> sub<T>(Tape&, const TensorT<T>&, const TensorT<T>&);            \
  template TensorT<T> mul<T>(Tape&, const TensorT<T>&, const TensorT<T>&);            \
  template TensorT<T> div<T>(Tape&, const TensorT<T>&, const TensorT<T>&);            \
  template TensorT<T> neg<T>(Tape&, const TensorT<T>&);                               \
  template TensorT<T> scale<T>(Tape&, const TensorT<T>&, T);                          \
  template TensorT<T> add_scalar<T>(Tape&, const TensorT<T>&, T);                     \
  template TensorT<T> exp<T>(Tape&, const TensorT<T>&);                               \
  template TensorT<T> log<T>(Tape&, const TensorT<T>&);                               \
  template TensorT<T> sqrt<T>(Tape&, const TensorT<T>&);                              \
  template TensorT<T> pow<T>(Tape&, const TensorT<T>&, T);                            \
  template TensorT<T> abs<T>(Tape&, const TensorT<T>&);                               \
  template TensorT<T> clamp<T>(Tape&, const TensorT<T>&, T, T);                       \
  template TensorT<T> relu<T>(Tape&, const TensorT<T>&);                              \
  template TensorT<T> leaky_relu<T>(Tape&, const TensorT<T>&, T);                     \
  template TensorT<T> sigmoid<T>(Tape&, const TensorT<T>&);                           \
  template TensorT<T> tanh<T>(Tape&, const TensorT<T>&);                              \
  template TensorT<T> softplus<T>(Tape&, const TensorT<T>&, T, T);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag

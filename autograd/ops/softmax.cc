#include "autograd/ops/softmax.h"

#include <cmath>
#include <limits>

#include "autograd/ops/reduce.h"

namespace cotreg::ag {

namespace {

template <typename T>
using Row = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;
template <typename T>
using ConstRow = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>;

// lse over the axis for every (outer, inner) pair. lse: (outer * inner).
template <typename T>
void lse_forward(const T* x, const AxisSplit& s, T* lse) {
#pragma omp parallel for if (s.outer * s.n * s.inner > 65536) schedule(static)
  for (int64_t o = 0; o < s.outer; ++o)
    for (int64_t i = 0; i < s.inner; ++i) {
      const T* xo = x + o * s.n * s.inner + i;
      T m = -std::numeric_limits<T>::infinity();
      for (int64_t k = 0; k < s.n; ++k) m = std::max(m, xo[k * s.inner]);
      if (!std::isfinite(m)) {
        lse[o * s.inner + i] = m;
        continue;
      }
      T acc = 0;
      for (int64_t k = 0; k < s.n; ++k) acc += std::exp(xo[k * s.inner] - m);
      lse[o * s.inner + i] = m + std::log(acc);
    }
}

enum class Kind { kSoftmax, kLogSoftmax };

template <typename T>
TensorT<T> softmax_like(Tape& tape, const TensorT<T>& x, int axis, Kind kind, const char* name) {
  check_contiguous(x, name);
  check_finite(x, name, /*allow_neg_inf=*/true);
  const AxisSplit s = split_axis(x.shape, axis, name);
  const T* px = x.data();
  TensorT<T> out = TensorT<T>::empty(x.shape);
  T* po = out.data();
  [[maybe_unused]] const int64_t n = x.numel();  // only the OpenMP if() clause reads it
  if (s.inner == 1) {
    // Contiguous rows: one vectorised exp pass per row (Eigen's SIMD exp).
#pragma omp parallel for if (n > 65536) schedule(static)
    for (int64_t o = 0; o < s.outer; ++o) {
      ConstRow<T> xr(px + o * s.n, s.n);
      Row<T> yr(po + o * s.n, s.n);
      const T m = s.n ? xr.maxCoeff() : T(0);
      if (!std::isfinite(m)) {  // fully masked row: softmax 0, log_softmax -inf
        yr.setConstant(kind == Kind::kSoftmax ? T(0) : -std::numeric_limits<T>::infinity());
        continue;
      }
      if (kind == Kind::kSoftmax) {
        yr = (xr - m).exp();
        yr *= T(1) / yr.sum();
      } else {
        yr = xr - (m + std::log((xr - m).exp().sum()));
      }
    }
  } else {
  std::vector<T> lse(s.outer * s.inner);
  const T ninf = -std::numeric_limits<T>::infinity();
  lse_forward(px, s, lse.data());
#pragma omp parallel for if (n > 65536) schedule(static)
  for (int64_t o = 0; o < s.outer; ++o)
    for (int64_t k = 0; k < s.n; ++k)
      for (int64_t i = 0; i < s.inner; ++i) {
        const int64_t j = (o * s.n + k) * s.inner + i;
        const T l = lse[o * s.inner + i];
        // a slice that is entirely -inf (fully masked: lse -inf) gives softmax 0 and log_softmax
        // -inf, as the rows path above, not NaN (-inf - -inf)
        const bool masked = !std::isfinite(l);
        po[j] = kind == Kind::kSoftmax ? (masked ? T(0) : std::exp(px[j] - l))
                                       : (masked ? ninf : px[j] - l);
      }
  }
  tape.record(name, {x}, out, [x = x.grad_handle(), out, s, kind] {
    const T* g = out.grad_data();
    const T* y = out.data();
    if (s.inner == 1) {
      bool fresh;
      T* dx = x.grad_data(&fresh);  // fresh: overwrite (no zero-fill pass over a big buffer)
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
      for (int64_t o = 0; o < s.outer; ++o) {
        ConstRow<T> gr(g + o * s.n, s.n), yr(y + o * s.n, s.n);
        Row<T> dr(dx + o * s.n, s.n);
        if (kind == Kind::kSoftmax) {
          if (fresh) dr = yr * (gr - (gr * yr).sum());
          else dr += yr * (gr - (gr * yr).sum());
        } else {
          if (fresh) dr.setZero();
          if (std::isfinite(yr.maxCoeff())) dr += gr - yr.exp() * gr.sum();
        }
      }
      return;
    }
    T* dx = x.grad_data();
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
    for (int64_t o = 0; o < s.outer; ++o)
      for (int64_t i = 0; i < s.inner; ++i) {
        const int64_t b = o * s.n * s.inner + i;
        T dot = 0;
        if (kind == Kind::kSoftmax) {
          for (int64_t k = 0; k < s.n; ++k) dot += g[b + k * s.inner] * y[b + k * s.inner];
          for (int64_t k = 0; k < s.n; ++k) dx[b + k * s.inner] += y[b + k * s.inner] * (g[b + k * s.inner] - dot);
        } else {
          // A fully masked slice (y all -inf, a constant): gradient 0, as on the rows path.
          T ymax = -std::numeric_limits<T>::infinity();
          for (int64_t k = 0; k < s.n; ++k) ymax = std::max(ymax, y[b + k * s.inner]);
          if (!std::isfinite(ymax)) continue;
          for (int64_t k = 0; k < s.n; ++k) dot += g[b + k * s.inner];
          for (int64_t k = 0; k < s.n; ++k) dx[b + k * s.inner] += g[b + k * s.inner] - std::exp(y[b + k * s.inner]) * dot;
        }
      }
  });
  return out;
}

}  // namespace

template <typename T>
TensorT<T> softmax(Tape& tape, const TensorT<T>& x, int axis) {
  return softmax_like(tape, x, axis, Kind::kSoftmax, "softmax");
}
template <typename T>
TensorT<T> log_softmax(Tape& tape, const TensorT<T>& x, int axis) {
  return softmax_like(tape, x, axis, Kind::kLogSoftmax, "log_softmax");
}

template <typename T>
TensorT<T> logsumexp(Tape& tape, const TensorT<T>& x, int axis, bool keepdim) {
  check_contiguous(x, "logsumexp");
  check_finite(x, "logsumexp", /*allow_neg_inf=*/true);
  const AxisSplit s = split_axis(x.shape, axis, "logsumexp");
  TensorT<T> out = TensorT<T>::empty(reduced_shape(x.shape, s.axis, keepdim));
  lse_forward(x.data(), s, out.data());
  tape.record("logsumexp", {x}, out, [x, out, s] {  // needs x and lse values
    const T* g = out.grad_data();
    const T* l = out.data();
    const T* px = x.data();
    T* dx = x.grad_data();
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
    for (int64_t o = 0; o < s.outer; ++o)
      for (int64_t k = 0; k < s.n; ++k)
        for (int64_t i = 0; i < s.inner; ++i) {
          const T li = l[o * s.inner + i];
          if (std::isfinite(li)) dx[(o * s.n + k) * s.inner + i] += g[o * s.inner + i] * std::exp(px[(o * s.n + k) * s.inner + i] - li);
        }
  });
  return out;
}

#define COTREG_INSTANTIATE(T)                                             \
  template TensorT<T> softmax<T>(Tape&, const TensorT<T>&, int);          \
  template TensorT<T> log_softmax<T>(Tape&, const TensorT<T>&, int);      \
  template TensorT<T> logsumexp<T>(Tape&, const TensorT<T>&, int, bool);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag

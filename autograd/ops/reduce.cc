#include "autograd/ops/reduce.h"

namespace cotreg::ag {

AxisSplit split_axis(const Shape& shape, int axis, const char* op) {
  const int nd = static_cast<int>(shape.size());
  const int a = axis < 0 ? axis + nd : axis;
  COTREG_CHECK(a >= 0 && a < nd, op << ": axis " << axis << " out of range for shape " << shape_str(shape));
  AxisSplit s{a, 1, shape[a], 1};
  for (int i = 0; i < a; ++i) s.outer *= shape[i];
  for (int i = a + 1; i < nd; ++i) s.inner *= shape[i];
  return s;
}

Shape reduced_shape(const Shape& shape, int axis, bool keepdim) {
  Shape out = shape;
  if (keepdim) out[axis] = 1;
  else out.erase(out.begin() + axis);
  return out;
}

namespace {

// sum (scale = 1) or mean (scale = 1/n) over one axis.
template <typename T>
TensorT<T> sum_scaled(Tape& tape, const TensorT<T>& x, int axis, bool keepdim, bool is_mean, const char* name) {
  check_contiguous(x, name);
  check_finite(x, name);
  const AxisSplit s = split_axis(x.shape, axis, name);
  TensorT<T> out = TensorT<T>::zeros(reduced_shape(x.shape, s.axis, keepdim));
  const T sc = is_mean ? T(1) / T(std::max<int64_t>(s.n, 1)) : T(1);
  const T* px = x.data();
  T* po = out.data();
  if (s.inner == 1) {  // contiguous runs: Eigen's vectorised sum (fixed order for a given n)
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
    for (int64_t o = 0; o < s.outer; ++o)
      po[o] = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>(px + o * s.n, s.n).sum();
  } else {
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
    for (int64_t o = 0; o < s.outer; ++o)
      for (int64_t k = 0; k < s.n; ++k)
        for (int64_t i = 0; i < s.inner; ++i) po[o * s.inner + i] += px[(o * s.n + k) * s.inner + i];
  }
  if (is_mean)
    for (int64_t i = 0; i < out.numel(); ++i) po[i] *= sc;
  tape.record(name, {x}, out, [x = x.grad_handle(), out = out.grad_handle(), s, sc]() mutable {
    const T* g = out.grad_data();
    T* dx = x.grad_data();
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
    for (int64_t o = 0; o < s.outer; ++o)
      for (int64_t k = 0; k < s.n; ++k)
        for (int64_t i = 0; i < s.inner; ++i) dx[(o * s.n + k) * s.inner + i] += sc * g[o * s.inner + i];
  });
  return out;
}

template <typename T>
TensorT<T> extreme(Tape& tape, const TensorT<T>& x, int axis, bool keepdim, bool is_max, const char* name) {
  check_contiguous(x, name);
  check_finite(x, name);
  const AxisSplit s = split_axis(x.shape, axis, name);
  COTREG_CHECK(s.n > 0, name << ": empty axis in shape " << shape_str(x.shape));
  TensorT<T> out = TensorT<T>::empty(reduced_shape(x.shape, s.axis, keepdim));
  auto arg = std::make_shared<std::vector<int64_t>>(out.numel());
  const T* px = x.data();
  T* po = out.data();
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
  for (int64_t o = 0; o < s.outer; ++o)
    for (int64_t i = 0; i < s.inner; ++i) {
      int64_t best = 0;
      T bv = px[o * s.n * s.inner + i];
      for (int64_t k = 1; k < s.n; ++k) {
        T v = px[(o * s.n + k) * s.inner + i];
        if (is_max ? v > bv : v < bv) { bv = v; best = k; }
      }
      po[o * s.inner + i] = bv;
      (*arg)[o * s.inner + i] = best;
    }
  tape.record(name, {x}, out, [x = x.grad_handle(), out = out.grad_handle(), s, arg]() mutable {
    const T* g = out.grad_data();
    T* dx = x.grad_data();
    for (int64_t o = 0; o < s.outer; ++o)
      for (int64_t i = 0; i < s.inner; ++i) dx[(o * s.n + (*arg)[o * s.inner + i]) * s.inner + i] += g[o * s.inner + i];
  });
  return out;
}

template <typename T>
TensorT<T> flat(const TensorT<T>& x) {
  TensorT<T> f = x;
  f.shape = {x.numel()};
  f.strides = {1};
  return f;
}

}  // namespace

template <typename T> TensorT<T> sum(Tape& t, const TensorT<T>& x, int axis, bool keepdim) { return sum_scaled(t, x, axis, keepdim, false, "sum"); }
template <typename T> TensorT<T> mean(Tape& t, const TensorT<T>& x, int axis, bool keepdim) { return sum_scaled(t, x, axis, keepdim, true, "mean"); }
template <typename T> TensorT<T> max(Tape& t, const TensorT<T>& x, int axis, bool keepdim) { return extreme(t, x, axis, keepdim, true, "max"); }
template <typename T> TensorT<T> min(Tape& t, const TensorT<T>& x, int axis, bool keepdim) { return extreme(t, x, axis, keepdim, false, "min"); }

template <typename T>
TensorT<T> sum_all(Tape& t, const TensorT<T>& x) {
  check_contiguous(x, "sum_all");
  // The flat view shares x's slot, so gradients land in x directly.
  return sum_scaled(t, flat(x), 0, false, false, "sum_all");
}
template <typename T>
TensorT<T> mean_all(Tape& t, const TensorT<T>& x) {
  check_contiguous(x, "mean_all");
  return sum_scaled(t, flat(x), 0, false, true, "mean_all");
}

#define COTREG_INSTANTIATE(T)                                          \
  template TensorT<T> sum<T>(Tape&, const TensorT<T>&, int, bool);     \
  template TensorT<T> mean<T>(Tape&, const TensorT<T>&, int, bool);    \
  template TensorT<T> max<T>(Tape&, const TensorT<T>&, int, bool);     \
  template TensorT<T> min<T>(Tape&, const TensorT<T>&, int, bool);     \
  template TensorT<T> sum_all<T>(Tape&, const TensorT<T>&);            \
  template TensorT<T> mean_all<T>(Tape&, const TensorT<T>&);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag

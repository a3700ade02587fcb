#include "autograd/ops/select.h"

namespace cotreg::ag {

template <typename T>
TensorT<T> masked_fill(Tape& tape, const TensorT<T>& x, const Mask& mask, T value) {
  check_contiguous(x, "masked_fill");
  check_finite(x, "masked_fill", true);
  const size_t k = mask.shape.size();
  COTREG_CHECK(mask.values && k <= x.shape.size() && Shape(x.shape.end() - k, x.shape.end()) == mask.shape,
               "masked_fill: mask shape " << shape_str(mask.shape) << " is not a trailing part of " << shape_str(x.shape));
  const int64_t mn = std::max<int64_t>(mask.numel(), 1), n = x.numel();
  TensorT<T> out = TensorT<T>::empty(x.shape);
  const T* px = x.data();
  const uint8_t* pm = mask.data();
  T* po = out.data();
#pragma omp parallel for if (n > 65536) schedule(static)
  for (int64_t i = 0; i < n; ++i) po[i] = pm[i % mn] ? value : px[i];
  tape.record("masked_fill", {x}, out, [x = x.grad_handle(), out = out.grad_handle(), mask, mn] {
    const T* g = out.grad_data();
    const uint8_t* pm = mask.data();
    bool fresh;
    T* dx = x.grad_data(&fresh);
    const int64_t n = x.numel();
#pragma omp parallel for if (n > 65536) schedule(static)
    for (int64_t i = 0; i < n; ++i) {
      const T gi = pm[i % mn] ? T(0) : g[i];
      dx[i] = fresh ? gi : dx[i] + gi;
    }
  });
  return out;
}

template <typename T>
TensorT<T> where(Tape& tape, const Mask& cond, const TensorT<T>& a, const TensorT<T>& b) {
  check_contiguous(a, "where");
  check_contiguous(b, "where");
  check_same_shape(a, b, "where");
  COTREG_CHECK(cond.values && cond.shape == a.shape,
               "where: condition shape " << shape_str(cond.shape) << " differs from " << shape_str(a.shape));
  TensorT<T> out = TensorT<T>::empty(a.shape);
  const int64_t n = a.numel();
  for (int64_t i = 0; i < n; ++i) out.data()[i] = cond.data()[i] ? a.data()[i] : b.data()[i];
  tape.record("where", {a, b}, out, [a = a.grad_handle(), b = b.grad_handle(), out = out.grad_handle(), cond] {
    const T* g = out.grad_data();
    const uint8_t* c = cond.data();
    T* da = a.requires_grad() ? a.grad_data() : nullptr;
    T* db = b.requires_grad() ? b.grad_data() : nullptr;
    for (int64_t i = 0; i < a.numel(); ++i) {
      if (c[i] && da) da[i] += g[i];
      if (!c[i] && db) db[i] += g[i];
    }
  });
  return out;
}

#define COTREG_INSTANTIATE(T)                                                           \
  template TensorT<T> masked_fill<T>(Tape&, const TensorT<T>&, const Mask&, T);         \
  template TensorT<T> where<T>(Tape&, const Mask&, const TensorT<T>&, const TensorT<T>&);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag

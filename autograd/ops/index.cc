#include "autograd/ops/index.h"

#include <cstring>

#include "autograd/ops/reduce.h"

namespace cotreg::ag {

namespace {
void check_indices(const Index& idx, int64_t n, int64_t pad, const char* op) {
  COTREG_CHECK(idx.values != nullptr, op << ": undefined index");
  const int64_t* p = idx.data();
  for (int64_t i = 0; i < idx.numel(); ++i)
    COTREG_CHECK((p[i] >= 0 && p[i] < n) || (pad >= 0 && p[i] == pad),
                 op << ": index " << p[i] << " at position " << i << " out of range [0, " << n << ")"
                    << (pad >= 0 ? " and not the padding index " + std::to_string(pad) : std::string()));
}
}  // namespace

template <typename T>
TensorT<T> index_select(Tape& tape, const TensorT<T>& x, const Index& idx, int64_t pad_index) {
  check_contiguous(x, "index_select");
  check_finite(x, "index_select");
  COTREG_CHECK(x.ndim() >= 1, "index_select: x must have at least 1 dim");
  const int64_t N = x.shape[0], row = x.numel() / std::max<int64_t>(N, 1);
  check_indices(idx, N, pad_index, "index_select");
  Shape os = idx.shape;
  os.insert(os.end(), x.shape.begin() + 1, x.shape.end());
  COTREG_CHECK(os.size() <= static_cast<size_t>(kMaxDims), "index_select: result " << shape_str(os) << " has > 4 dims");
  TensorT<T> out = TensorT<T>::empty(os);
  const int64_t M = idx.numel();
  const int64_t* pi = idx.data();
  const T* px = x.data();
  T* po = out.data();
#pragma omp parallel for if (M * row > 65536) schedule(static)
  for (int64_t m = 0; m < M; ++m) {
    if (pi[m] == pad_index) std::fill(po + m * row, po + (m + 1) * row, T(0));
    else std::memcpy(po + m * row, px + pi[m] * row, row * sizeof(T));
  }
  tape.record("index_select", {x}, out, [x = x.grad_handle(), out = out.grad_handle(), idx, pad_index, row] {
    const T* g = out.grad_data();
    T* dx = x.grad_data();
    const int64_t* pi = idx.data();
    // Serial over m: rows can repeat, and a fixed order keeps the sums deterministic.
    for (int64_t m = 0; m < idx.numel(); ++m)
      if (pi[m] != pad_index) accumulate(dx + pi[m] * row, g + m * row, row);
  });
  return out;
}

template <typename T>
TensorT<T> gather(Tape& tape, const TensorT<T>& x, int axis, const Index& idx) {
  check_contiguous(x, "gather");
  const AxisSplit s = split_axis(x.shape, axis, "gather");
  COTREG_CHECK(static_cast<int>(idx.shape.size()) == x.ndim(), "gather: index rank differs from " << shape_str(x.shape));
  for (int d = 0; d < x.ndim(); ++d)
    COTREG_CHECK(d == s.axis || idx.shape[d] == x.shape[d],
                 "gather: index shape " << shape_str(idx.shape) << " incompatible with " << shape_str(x.shape));
  check_indices(idx, s.n, -1, "gather");
  const int64_t K = idx.shape[s.axis];
  TensorT<T> out = TensorT<T>::empty(idx.shape);
  const int64_t* pi = idx.data();
  const T* px = x.data();
  T* po = out.data();
  for (int64_t o = 0; o < s.outer; ++o)
    for (int64_t k = 0; k < K; ++k)
      for (int64_t i = 0; i < s.inner; ++i) {
        const int64_t j = (o * K + k) * s.inner + i;
        po[j] = px[(o * s.n + pi[j]) * s.inner + i];
      }
  tape.record("gather", {x}, out, [x = x.grad_handle(), out = out.grad_handle(), idx, s, K] {
    const T* g = out.grad_data();
    T* dx = x.grad_data();
    const int64_t* pi = idx.data();
    for (int64_t o = 0; o < s.outer; ++o)
      for (int64_t k = 0; k < K; ++k)
        for (int64_t i = 0; i < s.inner; ++i) {
          const int64_t j = (o * K + k) * s.inner + i;
          dx[(o * s.n + pi[j]) * s.inner + i] += g[j];
        }
  });
  return out;
}

template <typename T>
TensorT<T> scatter_add(Tape& tape, const TensorT<T>& src, const Index& idx, int64_t num_rows, int64_t pad_index) {
  check_contiguous(src, "scatter_add");
  check_finite(src, "scatter_add");
  COTREG_CHECK(src.ndim() >= 1 && idx.shape == Shape({src.shape[0]}),
               "scatter_add: index shape " << shape_str(idx.shape) << " must be (" << (src.ndim() ? src.shape[0] : 0)
                                           << ") for src " << shape_str(src.shape));
  COTREG_CHECK(num_rows >= 0, "scatter_add: negative num_rows");
  check_indices(idx, num_rows, pad_index, "scatter_add");
  Shape os = src.shape;
  os[0] = num_rows;
  const int64_t M = src.shape[0], row = src.numel() / std::max<int64_t>(M, 1);
  TensorT<T> out = TensorT<T>::zeros(os);
  const int64_t* pi = idx.data();
  for (int64_t m = 0; m < M; ++m)
    if (pi[m] != pad_index) accumulate(out.data() + pi[m] * row, src.data() + m * row, row);
  tape.record("scatter_add", {src}, out, [src = src.grad_handle(), out = out.grad_handle(), idx, pad_index, row] {
    const T* g = out.grad_data();
    T* ds = src.grad_data();
    const int64_t* pi = idx.data();
#pragma omp parallel for if (src.numel() > 65536) schedule(static)
    for (int64_t m = 0; m < idx.numel(); ++m)
      if (pi[m] != pad_index) accumulate(ds + m * row, g + pi[m] * row, row);
  });
  return out;
}

#define COTREG_INSTANTIATE(T)                                                              \
  template TensorT<T> index_select<T>(Tape&, const TensorT<T>&, const Index&, int64_t);    \
  template TensorT<T> gather<T>(Tape&, const TensorT<T>&, int, const Index&);              \
  template TensorT<T> scatter_add<T>(Tape&, const TensorT<T>&, const Index&, int64_t, int64_t);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag

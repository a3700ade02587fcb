#include "autograd/ops/shape.h"

#include <cstring>

#include "autograd/ops/reduce.h"

namespace cotreg::ag {

namespace {
template <typename T>
TensorT<T> view_of(const TensorT<T>& x, const Shape& shape, int64_t offset) {
  TensorT<T> v;
  v.shape = shape;
  v.strides.assign(shape.size(), 1);
  for (int i = static_cast<int>(shape.size()) - 2; i >= 0; --i) v.strides[i] = v.strides[i + 1] * shape[i + 1];
  v.offset = offset;
  v.storage = x.storage;
  v.storage_size = x.storage_size;
  return v;  // fresh slot: gradients flow back through the recorded closure
}
}  // namespace

template <typename T>
TensorT<T> reshape(Tape& tape, const TensorT<T>& x, Shape shape) {
  check_contiguous(x, "reshape");
  int infer = -1;
  int64_t known = 1;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] == -1) {
      COTREG_CHECK(infer < 0, "reshape: more than one -1 in " << shape_str(shape));
      infer = static_cast<int>(i);
    } else {
      known *= shape[i];
    }
  }
  if (infer >= 0) {
    COTREG_CHECK(known > 0 && x.numel() % known == 0, "reshape: cannot infer -1 in " << shape_str(shape) << " from " << shape_str(x.shape));
    shape[infer] = x.numel() / known;
  }
  COTREG_CHECK(shape_numel(shape) == x.numel() && shape.size() <= static_cast<size_t>(kMaxDims),
               "reshape: " << shape_str(x.shape) << " -> " << shape_str(shape) << " changes numel or has > 4 dims");
  TensorT<T> out = view_of(x, shape, x.offset);
  tape.record("reshape", {x}, out, [x = x.grad_handle(), out = out.grad_handle()] {
    bool fresh;
    T* dx = x.grad_data(&fresh);
    if (fresh) std::memcpy(dx, out.grad_data(), x.numel() * sizeof(T));
    else accumulate(dx, out.grad_data(), x.numel());
  });
  return out;
}

template <typename T>
TensorT<T> permute(Tape& tape, const TensorT<T>& x, const std::vector<int>& perm) {
  check_contiguous(x, "permute");
  const int nd = x.ndim();
  COTREG_CHECK(static_cast<int>(perm.size()) == nd, "permute: " << perm.size() << " axes for shape " << shape_str(x.shape));
  std::vector<bool> seen(nd, false);
  Shape os(nd), in_str_perm(4, 0), od(4, 1);
  for (int i = 0; i < nd; ++i) {
    COTREG_CHECK(perm[i] >= 0 && perm[i] < nd && !seen[perm[i]], "permute: invalid permutation for " << shape_str(x.shape));
    seen[perm[i]] = true;
    os[i] = x.shape[perm[i]];
  }
  // out index (padded to 4-D) -> input offset via the permuted input strides.
  for (int i = 0; i < nd; ++i) {
    in_str_perm[4 - nd + i] = x.strides[perm[i]];
    od[4 - nd + i] = os[i];
  }
  TensorT<T> out = TensorT<T>::empty(os);
  auto walk = [od, in_str_perm](auto f) {
    int64_t o = 0;
    for (int64_t i0 = 0; i0 < od[0]; ++i0)
      for (int64_t i1 = 0; i1 < od[1]; ++i1)
        for (int64_t i2 = 0; i2 < od[2]; ++i2) {
          const int64_t base = i0 * in_str_perm[0] + i1 * in_str_perm[1] + i2 * in_str_perm[2];
          for (int64_t i3 = 0; i3 < od[3]; ++i3, ++o) f(o, base + i3 * in_str_perm[3]);
        }
  };
  const T* px = x.data();
  T* po = out.data();
  walk([&](int64_t o, int64_t i) { po[o] = px[i]; });
  tape.record("permute", {x}, out, [x = x.grad_handle(), out = out.grad_handle(), walk] {
    const T* g = out.grad_data();
    bool fresh;
    T* dx = x.grad_data(&fresh);  // a permutation writes every element exactly once
    if (fresh) walk([&](int64_t o, int64_t i) { dx[i] = g[o]; });
    else walk([&](int64_t o, int64_t i) { dx[i] += g[o]; });
  });
  return out;
}

template <typename T>
TensorT<T> transpose(Tape& tape, const TensorT<T>& x, int a0, int a1) {
  const int nd = x.ndim();
  a0 = a0 < 0 ? a0 + nd : a0;
  a1 = a1 < 0 ? a1 + nd : a1;
  COTREG_CHECK(a0 >= 0 && a0 < nd && a1 >= 0 && a1 < nd, "transpose: axes out of range for " << shape_str(x.shape));
  std::vector<int> perm(nd);
  for (int i = 0; i < nd; ++i) perm[i] = i;
  std::swap(perm[a0], perm[a1]);
  return permute(tape, x, perm);
}

template <typename T>
TensorT<T> concat(Tape& tape, const std::vector<TensorT<T>>& xs, int axis) {
  COTREG_CHECK(!xs.empty(), "concat: no inputs");
  const AxisSplit s0 = split_axis(xs[0].shape, axis, "concat");
  Shape os = xs[0].shape;
  int64_t total = 0;
  std::vector<int64_t> sizes;
  for (const auto& x : xs) {
    check_contiguous(x, "concat");
    COTREG_CHECK(x.ndim() == xs[0].ndim(), "concat: rank mismatch " << shape_str(x.shape) << " vs " << shape_str(xs[0].shape));
    for (int d = 0; d < x.ndim(); ++d)
      COTREG_CHECK(d == s0.axis || x.shape[d] == os[d],
                   "concat: shape " << shape_str(x.shape) << " does not match " << shape_str(xs[0].shape) << " off axis " << s0.axis);
    sizes.push_back(x.shape[s0.axis]);
    total += x.shape[s0.axis];
  }
  os[s0.axis] = total;
  TensorT<T> out = TensorT<T>::empty(os);
  // For each outer index, copy each input's (size * inner) block in turn.
  auto copy = [s0, sizes, total](auto f) {
    int64_t pos = 0;
    for (size_t k = 0; k < sizes.size(); ++k) {
      const int64_t blk = sizes[k] * s0.inner;
      for (int64_t o = 0; o < s0.outer; ++o) f(k, o * blk, (o * total + pos) * s0.inner, blk);
      pos += sizes[k];
    }
  };
  T* po = out.data();
  copy([&](size_t k, int64_t src, int64_t dst, int64_t n) { std::memcpy(po + dst, xs[k].data() + src, n * sizeof(T)); });
  std::vector<TensorT<T>> handles;
  for (const auto& x : xs) handles.push_back(x.grad_handle());
  tape.record("concat", xs, out, [xs = std::move(handles), out = out.grad_handle(), copy] {
    const T* g = out.grad_data();
    copy([&](size_t k, int64_t src, int64_t dst, int64_t n) {
      if (xs[k].requires_grad()) accumulate(xs[k].grad_data() + src, g + dst, n);
    });
  });
  return out;
}

template <typename T>
TensorT<T> slice(Tape& tape, const TensorT<T>& x, int axis, int64_t start, int64_t end) {
  check_contiguous(x, "slice");
  const AxisSplit s = split_axis(x.shape, axis, "slice");
  COTREG_CHECK(0 <= start && start <= end && end <= s.n,
               "slice: range [" << start << ", " << end << ") out of bounds for axis " << s.axis << " of " << shape_str(x.shape));
  Shape os = x.shape;
  os[s.axis] = end - start;
  const int64_t len = end - start;
  if (s.outer == 1) {  // a contiguous block: view
    TensorT<T> out = view_of(x, os, x.offset + start * s.inner);
    tape.record("slice", {x}, out, [x = x.grad_handle(), out = out.grad_handle(), start, s] {
      accumulate(x.grad_data() + start * s.inner, out.grad_data(), out.numel());
    });
    return out;
  }
  TensorT<T> out = TensorT<T>::empty(os);
  for (int64_t o = 0; o < s.outer; ++o)
    std::memcpy(out.data() + o * len * s.inner, x.data() + (o * s.n + start) * s.inner, len * s.inner * sizeof(T));
  tape.record("slice", {x}, out, [x = x.grad_handle(), out = out.grad_handle(), start, len, s] {
    const T* g = out.grad_data();
    T* dx = x.grad_data();
    for (int64_t o = 0; o < s.outer; ++o) accumulate(dx + (o * s.n + start) * s.inner, g + o * len * s.inner, len * s.inner);
  });
  return out;
}

#define COTREG_INSTANTIATE(T)                                                            \
  template TensorT<T> reshape<T>(Tape&, const TensorT<T>&, Shape);                       \
  template TensorT<T> permute<T>(Tape&, const TensorT<T>&, const std::vector<int>&);     \
  template TensorT<T> transpose<T>(Tape&, const TensorT<T>&, int, int);                  \
  template TensorT<T> concat<T>(Tape&, const std::vector<TensorT<T>>&, int);             \
  template TensorT<T> slice<T>(Tape&, const TensorT<T>&, int, int64_t, int64_t);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag

#include "autograd/tensor.h"

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <sstream>

namespace cotreg::ag {

std::string shape_str(const Shape& s) {
  std::ostringstream os;
  os << "(";
  for (size_t i = 0; i < s.size(); ++i) os << (i ? ", " : "") << s[i];
  os << ")";
  return os.str();
}

int64_t shape_numel(const Shape& s) {
  int64_t n = 1;
  for (int64_t d : s) n *= d;
  return n;
}

namespace {
std::atomic<int64_t> g_live{0}, g_peak{0};
}  // namespace

MemoryStats memory_stats() { return MemoryStats{g_live.load(), g_peak.load()}; }
void memory_reset_peak() { g_peak.store(g_live.load()); }

template <typename T>
std::shared_ptr<T[]> alloc_buffer(int64_t n) {
  const int64_t bytes = static_cast<int64_t>(sizeof(T)) * std::max<int64_t>(n, 1);
  const int64_t live = g_live.fetch_add(bytes) + bytes;
  int64_t peak = g_peak.load();
  while (live > peak && !g_peak.compare_exchange_weak(peak, live)) {
  }
  // 64-byte aligned: Eigen's vectorised reductions (softmax, sums) peel by address alignment,
  // so an unaligned buffer would make the summation order, and the result, vary run to run.
  void* p = std::aligned_alloc(64, (bytes + 63) / 64 * 64);
  COTREG_CHECK(p != nullptr, "tensor: out of memory allocating " << bytes << " bytes");
  return std::shared_ptr<T[]>(static_cast<T*>(p), [bytes](T* q) {
    g_live.fetch_sub(bytes);
    std::free(q);
  });
}
template std::shared_ptr<float[]> alloc_buffer<float>(int64_t);
template std::shared_ptr<double[]> alloc_buffer<double>(int64_t);

namespace {
Shape contiguous_strides(const Shape& shape) {
  Shape st(shape.size());
  int64_t s = 1;
  for (int i = static_cast<int>(shape.size()) - 1; i >= 0; --i) {
    st[i] = s;
    s *= shape[i];
  }
  return st;
}
bool g_check_finite = [] {
  const char* e = std::getenv("COTREG_CHECK_FINITE");
  return e != nullptr && std::string(e) == "1";
}();
}  // namespace

template <typename T>
TensorT<T> TensorT<T>::empty(const Shape& shape) {
  COTREG_CHECK(shape.size() <= static_cast<size_t>(kMaxDims),
               "tensor: at most " << kMaxDims << " dimensions, got " << shape_str(shape));
  for (int64_t d : shape) COTREG_CHECK(d >= 0, "tensor: negative dimension in " << shape_str(shape));
  TensorT t;
  t.shape = shape;
  t.strides = contiguous_strides(shape);
  t.storage_size = shape_numel(shape);
  t.storage = alloc_buffer<T>(t.storage_size);
  return t;
}

template <typename T>
TensorT<T> TensorT<T>::zeros(const Shape& shape) {
  return full(shape, T(0));
}

template <typename T>
TensorT<T> TensorT<T>::full(const Shape& shape, T value) {
  TensorT t = empty(shape);
  std::fill(t.storage.get(), t.storage.get() + t.storage_size, value);
  return t;
}

template <typename T>
TensorT<T> TensorT<T>::from_vector(const Shape& shape, const std::vector<T>& values) {
  COTREG_CHECK(static_cast<int64_t>(values.size()) == shape_numel(shape),
               "tensor::from_vector: " << values.size() << " values for shape " << shape_str(shape));
  TensorT t = empty(shape);
  std::copy(values.begin(), values.end(), t.storage.get());
  return t;
}

template <typename T>
TensorT<T> TensorT<T>::randn(const Shape& shape, uint64_t seed, T stddev) {
  TensorT t = empty(shape);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int64_t i = 0; i < t.storage_size; ++i) t.storage[i] = static_cast<T>(stddev * nd(rng));
  return t;
}

template <typename T>
TensorT<T> TensorT<T>::uniform(const Shape& shape, uint64_t seed, T lo, T hi) {
  TensorT t = empty(shape);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ud(lo, hi);
  for (int64_t i = 0; i < t.storage_size; ++i) t.storage[i] = static_cast<T>(ud(rng));
  return t;
}

template <typename T>
int64_t TensorT<T>::dim(int axis) const {
  int a = axis < 0 ? axis + ndim() : axis;
  COTREG_CHECK(a >= 0 && a < ndim(), "tensor: axis " << axis << " out of range for shape " << shape_str(shape));
  return shape[a];
}

template <typename T>
bool TensorT<T>::is_contiguous() const {
  int64_t s = 1;
  for (int i = ndim() - 1; i >= 0; --i) {
    if (shape[i] != 1 && strides[i] != s) return false;
    s *= shape[i];
  }
  return true;
}

template <typename T>
T TensorT<T>::item() const {
  COTREG_CHECK(numel() == 1, "tensor::item: tensor of shape " << shape_str(shape) << " is not a scalar");
  return data()[0];
}

template <typename T>
std::vector<T> TensorT<T>::to_vector() const {
  check_contiguous(*this, "to_vector");
  return std::vector<T>(data(), data() + numel());
}

template <typename T>
TensorT<T> TensorT<T>::clone() const {
  check_contiguous(*this, "clone");
  TensorT t = empty(shape);
  std::memcpy(t.data(), data(), sizeof(T) * numel());
  return t;
}

template <typename T>
TensorT<T> TensorT<T>::detach() const {
  TensorT t = *this;
  t.slot = std::make_shared<GradSlot<T>>();
  return t;
}

template <typename T>
template <typename U>
TensorT<U> TensorT<T>::cast() const {
  check_contiguous(*this, "cast");
  TensorT<U> t = TensorT<U>::empty(shape);
  const T* src = data();
  for (int64_t i = 0; i < numel(); ++i) t.data()[i] = static_cast<U>(src[i]);
  return t;
}

template <typename T>
TensorT<T>& TensorT<T>::set_requires_grad(bool on) {
  COTREG_CHECK(slot->producer < 0,
               "set_requires_grad: only leaf tensors can change requires_grad (this one is an op output)");
  slot->requires_grad = on;
  return *this;
}

template <typename T>
T* TensorT<T>::grad_data() const {
  if (!slot->grad) {
    int64_t n = numel();
    slot->grad = alloc_buffer<T>(n);
    std::fill(slot->grad.get(), slot->grad.get() + n, T(0));
  }
  return slot->grad.get();
}

template <typename T>
T* TensorT<T>::grad_data(bool* fresh) const {
  *fresh = slot->grad == nullptr;
  if (*fresh) slot->grad = alloc_buffer<T>(numel());
  return slot->grad.get();
}

template <typename T>
TensorT<T> TensorT<T>::grad() const {
  TensorT g;
  g.shape = shape;
  g.strides = contiguous_strides(shape);
  if (slot->grad) {
    g.storage = slot->grad;
    g.storage_size = numel();
  } else {
    g = zeros(shape);
  }
  return g;
}

template <typename T>
void TensorT<T>::zero_grad() {
  if (slot->grad) std::fill(slot->grad.get(), slot->grad.get() + numel(), T(0));
}

template <typename T>
void check_contiguous(const TensorT<T>& x, const char* op) {
  COTREG_CHECK(x.defined(), op << ": undefined tensor");
  COTREG_CHECK(x.is_contiguous(), op << ": tensor of shape " << shape_str(x.shape) << " is not contiguous");
}

template <typename T>
void check_same_shape(const TensorT<T>& a, const TensorT<T>& b, const char* op) {
  COTREG_CHECK(a.shape == b.shape, op << ": shape mismatch " << shape_str(a.shape) << " vs " << shape_str(b.shape));
}

bool check_finite_enabled() { return g_check_finite; }
void set_check_finite(bool on) { g_check_finite = on; }

template <typename T>
void check_finite(const TensorT<T>& x, const char* op, bool allow_neg_inf) {
  if (!g_check_finite) return;
  const T* p = x.data();
  for (int64_t i = 0; i < x.numel(); ++i)
    COTREG_CHECK(std::isfinite(p[i]) || (allow_neg_inf && p[i] == -std::numeric_limits<T>::infinity()), op << ": non-finite value " << p[i] << " at flat index " << i
                                         << (x.name().empty() ? "" : " of '" + x.name() + "'")
                                         << " (shape " << shape_str(x.shape) << ")");
}

#define COTREG_INSTANTIATE(T)                                         \
  template struct TensorT<T>;                                         \
  template void check_contiguous<T>(const TensorT<T>&, const char*);  \
  template void check_same_shape<T>(const TensorT<T>&, const TensorT<T>&, const char*); \
  template void check_finite<T>(const TensorT<T>&, const char*, bool);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE
template TensorT<double> TensorT<float>::cast<double>() const;
template TensorT<float> TensorT<double>::cast<float>() const;
template TensorT<float> TensorT<float>::cast<float>() const;
template TensorT<double> TensorT<double>::cast<double>() const;

}  // namespace cotreg::ag

// TensorT<T>: shape (up to 4-D) + strides + offset over a shared contiguous buffer, plus a
// shared autograd slot (requires_grad flag, lazily allocated gradient buffer, producer id).
//
// Copies of a TensorT are cheap handles: they share the data buffer and the autograd slot, so
// a parameter captured by a backward closure and the same parameter held by an optimiser see
// one gradient. Views are made only by explicit ops (reshape, slice along axis 0); every kernel
// starts with COTREG_CHECK(x.is_contiguous()). float for training, double for gradchecks.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/check.h"

namespace cotreg::ag {

using Shape = std::vector<int64_t>;
constexpr int kMaxDims = 4;

std::string shape_str(const Shape& s);  // "(2, 3)"

// Bytes held by tensor buffers (values + gradients) right now and at the peak since the last
// memory_reset_peak(). Diagnostics for benchmarks; thread-safe.
struct MemoryStats {
  int64_t live_bytes = 0;
  int64_t peak_bytes = 0;
};
MemoryStats memory_stats();
void memory_reset_peak();
// A tracked uninitialised buffer of n elements (what tensors and gradients are made of).
template <typename T>
std::shared_ptr<T[]> alloc_buffer(int64_t n);
int64_t shape_numel(const Shape& s);

// Autograd bookkeeping shared by all handles of one tensor.
template <typename T>
struct GradSlot {
  bool requires_grad = false;
  int64_t producer = -1;             // tape entry that produced this tensor, -1 for a leaf
  uint64_t tape_id = 0;  // Tape::id() of the tape that holds the producer entry (0: none)
  std::shared_ptr<T[]> grad;         // contiguous, numel entries, allocated on first use
  std::string name;                  // optional, for error messages and checkpoints
};

template <typename T>
struct TensorT {
  Shape shape;
  Shape strides;  // in elements
  int64_t offset = 0;
  std::shared_ptr<T[]> storage;
  int64_t storage_size = 0;
  std::shared_ptr<GradSlot<T>> slot = std::make_shared<GradSlot<T>>();

  // ---- construction (all contiguous; `empty` leaves values uninitialised)
  static TensorT empty(const Shape& shape);
  static TensorT zeros(const Shape& shape);
  static TensorT full(const Shape& shape, T value);
  static TensorT from_vector(const Shape& shape, const std::vector<T>& values);
  static TensorT scalar(T value) { return full({}, value); }
  // Deterministic fills from a seed (std::mt19937_64).
  static TensorT randn(const Shape& shape, uint64_t seed, T stddev = T(1));
  static TensorT uniform(const Shape& shape, uint64_t seed, T lo, T hi);

  // ---- shape
  int ndim() const { return static_cast<int>(shape.size()); }
  int64_t numel() const { return shape_numel(shape); }
  int64_t dim(int axis) const;  // negative axes count from the end
  bool is_contiguous() const;
  bool defined() const { return storage != nullptr; }

  // ---- data (kernels: check contiguity first)
  T* data() { return storage.get() + offset; }
  const T* data() const { return storage.get() + offset; }
  T item() const;                       // the single value of a 1-element tensor
  std::vector<T> to_vector() const;     // contiguous copy
  TensorT clone() const;                // deep copy of the values, new (leaf, no-grad) slot
  TensorT detach() const;               // shares values, new (leaf, no-grad) slot
  // Shape + slot without the values: what a backward closure captures for a tensor whose values
  // it does not need (so the buffer is freed as soon as nothing else uses it).
  TensorT grad_handle() const {
    TensorT h;
    h.shape = shape;
    h.strides = strides;
    h.slot = slot;
    return h;
  }
  template <typename U>
  TensorT<U> cast() const;              // deep copy to another dtype, no grad

  // ---- autograd
  bool requires_grad() const { return slot->requires_grad; }
  TensorT& set_requires_grad(bool on = true);
  bool has_grad() const { return slot->grad != nullptr; }
  // Gradient buffer (numel, contiguous); allocated as zeros on first call.
  T* grad_data() const;  // const: the slot is shared state, so closures can use const captures
  // For kernels that can either overwrite or accumulate: if no gradient exists yet, allocates
  // it UNINITIALISED and sets *fresh = true (the caller must then write every element, e.g. a
  // GEMM with beta = 0); otherwise returns the existing buffer with *fresh = false (+=).
  T* grad_data(bool* fresh) const;
  // The gradient as a tensor sharing the buffer (zeros if none yet). No grad slot.
  TensorT grad() const;
  void zero_grad();
  const std::string& name() const { return slot->name; }
  TensorT& set_name(std::string n) { slot->name = std::move(n); return *this; }
};

using Tensor = TensorT<float>;
using TensorD = TensorT<double>;

// Non-differentiable integer array (indices, masks): shape + shared immutable values, cheap to
// capture in backward closures.
template <typename V>
struct ConstArray {
  Shape shape;
  std::shared_ptr<const std::vector<V>> values;
  static ConstArray from_vector(const Shape& shape, std::vector<V> v) {
    COTREG_CHECK(static_cast<int64_t>(v.size()) == shape_numel(shape),
                 "from_vector: " << v.size() << " values for shape " << shape_str(shape));
    return ConstArray{shape, std::make_shared<const std::vector<V>>(std::move(v))};
  }
  int64_t numel() const { return shape_numel(shape); }
  const V* data() const { return values->data(); }
};
using Index = ConstArray<int64_t>;  // gather/scatter indices
using Mask = ConstArray<uint8_t>;   // 1 = true

// Row-major Eigen maps over a contiguous 2-D tensor (or any tensor viewed as rows x cols).
template <typename T>
using MatMap = Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
template <typename T>
using ConstMatMap = Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

// Shape/contiguity preconditions shared by all kernels. `op` names the caller in the message.
template <typename T>
void check_contiguous(const TensorT<T>& x, const char* op);
template <typename T>
void check_same_shape(const TensorT<T>& a, const TensorT<T>& b, const char* op);
// Debug check (off by default): throw if x holds NaN/Inf. Enabled by set_check_finite(true) or
// the environment variable COTREG_CHECK_FINITE=1; every op with a numeric kernel calls it on its
// inputs (pure copies like reshape/permute/concat do not).
// allow_neg_inf: -inf is legal (masked logits into softmax/logsumexp).
bool check_finite_enabled();
void set_check_finite(bool on);
template <typename T>
void check_finite(const TensorT<T>& x, const char* op, bool allow_neg_inf = false);

}  // namespace cotreg::ag

// Shape ops. reshape and slice along axis 0 are views (share the buffer); permute/transpose,
// concat and slice along other axes copy into a contiguous output.
#pragma once

#include <initializer_list>
#include <vector>

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

// New shape with the same numel; one entry may be -1 (inferred). Input must be contiguous.
template <typename T> TensorT<T> reshape(Tape& tape, const TensorT<T>& x, Shape shape);
// out.shape[i] = x.shape[perm[i]].
template <typename T> TensorT<T> permute(Tape& tape, const TensorT<T>& x, const std::vector<int>& perm);
template <typename T> TensorT<T> transpose(Tape& tape, const TensorT<T>& x, int a0, int a1);
// Concatenate along `axis`; all other dims must agree.
template <typename T> TensorT<T> concat(Tape& tape, const std::vector<TensorT<T>>& xs, int axis);
template <typename T> TensorT<T> concat(Tape& tape, std::initializer_list<TensorT<T>> xs, int axis) {
  return concat(tape, std::vector<TensorT<T>>(xs), axis);
}
// Elements [start, end) along `axis`.
template <typename T> TensorT<T> slice(Tape& tape, const TensorT<T>& x, int axis, int64_t start, int64_t end);

}  // namespace cotreg::ag

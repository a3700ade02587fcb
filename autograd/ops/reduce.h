// Reductions over one axis (negative axes count from the end) or over everything.
// max/min: the gradient goes to the first arg-extreme element (ties broken by lowest index).
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

template <typename T> TensorT<T> sum(Tape& tape, const TensorT<T>& x, int axis, bool keepdim = false);
template <typename T> TensorT<T> mean(Tape& tape, const TensorT<T>& x, int axis, bool keepdim = false);
template <typename T> TensorT<T> max(Tape& tape, const TensorT<T>& x, int axis, bool keepdim = false);
template <typename T> TensorT<T> min(Tape& tape, const TensorT<T>& x, int axis, bool keepdim = false);
template <typename T> TensorT<T> sum_all(Tape& tape, const TensorT<T>& x);   // -> shape ()
template <typename T> TensorT<T> mean_all(Tape& tape, const TensorT<T>& x);  // -> shape ()

// (outer, n, inner) split of x's shape around `axis`, shared by reductions and softmax.
struct AxisSplit {
  int axis;
  int64_t outer, n, inner;
};
AxisSplit split_axis(const Shape& shape, int axis, const char* op);
Shape reduced_shape(const Shape& shape, int axis, bool keepdim);

}  // namespace cotreg::ag

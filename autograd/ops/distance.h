// Pairwise Euclidean distances and L2 normalisation, both safe at zero.
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

// d_ij = ||x_i - y_j|| for x: (N, D), y: (M, D) -> (N, M), via ||x||^2 + ||y||^2 - 2 x y^T (one
// GEMM), clamped at 0. The gradient of a zero distance is defined as 0 (subgradient).
template <typename T>
TensorT<T> cdist(Tape& tape, const TensorT<T>& x, const TensorT<T>& y);

// y = x / max(||x||, eps) along the last axis (torch.nn.functional.normalize). Rows shorter
// than eps are divided by eps (no NaN at zero).
template <typename T>
TensorT<T> l2_normalize(Tape& tape, const TensorT<T>& x, T eps = T(1e-12));

}  // namespace cotreg::ag

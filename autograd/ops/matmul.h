// Matrix products on the GEMM in autograd/gemm.h. Transpose flags avoid materialising A^T/B^T.
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

// a: (M, K) [(K, M) if trans_a], b: (K, N) [(N, K) if trans_b] -> (M, N).
template <typename T>
TensorT<T> matmul(Tape& tape, const TensorT<T>& a, const TensorT<T>& b, bool trans_a = false, bool trans_b = false);

// Batched: a: (B, M, K), b: (B, K, N) (same flags per batch) -> (B, M, N).
template <typename T>
TensorT<T> bmm(Tape& tape, const TensorT<T>& a, const TensorT<T>& b, bool trans_a = false, bool trans_b = false);

// Fused y = x W^T + bias (torch.nn.Linear layout). x: (N, in), w: (out, in), bias: (out) or
// undefined (TensorT<T>{} with no storage) -> (N, out).
template <typename T>
TensorT<T> linear(Tape& tape, const TensorT<T>& x, const TensorT<T>& w, const TensorT<T>& bias);

}  // namespace cotreg::ag

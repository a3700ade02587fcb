// Mask-driven selection: masked_fill and where.
#pragma once

#include <memory>
#include <vector>

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

// out = mask ? value : x. The mask has x's shape or a trailing part of it, repeated over the
// leading dims (e.g. an (N, M) attention mask over (H, N, M) scores). Gradient 0 where masked.
template <typename T>
TensorT<T> masked_fill(Tape& tape, const TensorT<T>& x, const Mask& mask, T value);

// out = cond ? a : b elementwise (a, b, cond: same shape).
template <typename T>
TensorT<T> where(Tape& tape, const Mask& cond, const TensorT<T>& a, const TensorT<T>& b);

}  // namespace cotreg::ag

// Integer-indexed ops: row gathers (neighbour lists with a padding index), torch.gather along an
// axis, and scatter-add of rows. Indices are validated up front (out-of-range -> clear error).
#pragma once

#include <memory>
#include <vector>

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

// out[i..., :] = x[idx[i...], :] for x: (N, C...) -> (idx.shape..., C...). Entries equal to
// pad_index (>= 0, typically N, the "shadow" neighbour) give zero rows; pass -1 for no padding.
template <typename T>
TensorT<T> index_select(Tape& tape, const TensorT<T>& x, const Index& idx, int64_t pad_index = -1);

// torch.gather: idx has x's rank and shape except along `axis`; out[..., k, ...] = x[..., idx[..., k, ...], ...].
template <typename T>
TensorT<T> gather(Tape& tape, const TensorT<T>& x, int axis, const Index& idx);

// out: (num_rows, C...) zeros, out[idx[m], :] += src[m, :] for src: (M, C...), idx: (M).
// Entries equal to pad_index are dropped.
template <typename T>
TensorT<T> scatter_add(Tape& tape, const TensorT<T>& src, const Index& idx, int64_t num_rows, int64_t pad_index = -1);

}  // namespace cotreg::ag

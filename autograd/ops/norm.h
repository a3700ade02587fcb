// Normalisation layers on point-major features (rows = points, columns = channels).
// Biased variance and eps inside the sqrt, as torch. weight/bias may be undefined (TensorT<T>{})
// for no affine transform; otherwise both are (C).
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

// Over the last axis of x (..., C): y = (x - mean) / sqrt(var + eps) * w + b.
template <typename T>
TensorT<T> layer_norm(Tape& tape, const TensorT<T>& x, const TensorT<T>& weight, const TensorT<T>& bias, T eps = T(1e-5));

// x: (N, C) or (B, N, C). Channels split into `groups` groups of C/groups; statistics per
// (batch, group) over the N points and the group's channels (torch.nn.GroupNorm on (B, C, N)).
template <typename T>
TensorT<T> group_norm(Tape& tape, const TensorT<T>& x, int64_t groups, const TensorT<T>& weight,
                      const TensorT<T>& bias, T eps = T(1e-5));

// Instance norm over points: statistics per (batch, channel) over the N points
// (torch.nn.InstanceNorm1d on (B, C, N)); group_norm with one channel per group.
template <typename T>
TensorT<T> instance_norm(Tape& tape, const TensorT<T>& x, const TensorT<T>& weight, const TensorT<T>& bias,
                         T eps = T(1e-5));

}  // namespace cotreg::ag

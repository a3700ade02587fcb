// Numerically stable softmax family along one axis (max-subtracted).
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

// y = exp(x - lse(x)); backward dx = y * (dy - sum(dy * y)).
template <typename T> TensorT<T> softmax(Tape& tape, const TensorT<T>& x, int axis = -1);
// y = x - lse(x); backward dx = dy - softmax(x) * sum(dy).
template <typename T> TensorT<T> log_softmax(Tape& tape, const TensorT<T>& x, int axis = -1);
// lse(x) = m + log(sum(exp(x - m))), m = max(x); backward dx = dy * softmax(x). All -inf -> -inf.
template <typename T> TensorT<T> logsumexp(Tape& tape, const TensorT<T>& x, int axis = -1, bool keepdim = false);

}  // namespace cotreg::ag

// Elementwise ops. Binary ops broadcast NumPy-style (shapes aligned from the right, size-1
// dimensions stretch); their backward sums the gradient over the broadcast dimensions.
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

Shape broadcast_shape(const Shape& a, const Shape& b);  // throws on incompatible shapes

template <typename T> TensorT<T> add(Tape& tape, const TensorT<T>& a, const TensorT<T>& b);
template <typename T> TensorT<T> sub(Tape& tape, const TensorT<T>& a, const TensorT<T>& b);
template <typename T> TensorT<T> mul(Tape& tape, const TensorT<T>& a, const TensorT<T>& b);
template <typename T> TensorT<T> div(Tape& tape, const TensorT<T>& a, const TensorT<T>& b);

template <typename T> TensorT<T> neg(Tape& tape, const TensorT<T>& x);
template <typename T> TensorT<T> scale(Tape& tape, const TensorT<T>& x, T s);       // s * x
template <typename T> TensorT<T> add_scalar(Tape& tape, const TensorT<T>& x, T s);  // x + s
template <typename T> TensorT<T> exp(Tape& tape, const TensorT<T>& x);
template <typename T> TensorT<T> log(Tape& tape, const TensorT<T>& x);    // x > 0 expected
template <typename T> TensorT<T> sqrt(Tape& tape, const TensorT<T>& x);   // d/dx at 0 is +inf
template <typename T> TensorT<T> pow(Tape& tape, const TensorT<T>& x, T p);  // x^p (scalar p)
template <typename T> TensorT<T> abs(Tape& tape, const TensorT<T>& x);    // d/dx at 0 := 0
// clamp(x, lo, hi); gradient 1 strictly inside (lo, hi), 0 outside (at the bounds: 1, as torch).
template <typename T> TensorT<T> clamp(Tape& tape, const TensorT<T>& x, T lo, T hi);

template <typename T> TensorT<T> relu(Tape& tape, const TensorT<T>& x);  // d/dx at 0 := 0
template <typename T> TensorT<T> leaky_relu(Tape& tape, const TensorT<T>& x, T slope = T(0.01));
template <typename T> TensorT<T> sigmoid(Tape& tape, const TensorT<T>& x);
template <typename T> TensorT<T> tanh(Tape& tape, const TensorT<T>& x);
// softplus(x) = log(1 + exp(beta x)) / beta, linear above `threshold` (as torch).
template <typename T> TensorT<T> softplus(Tape& tape, const TensorT<T>& x, T beta = T(1), T threshold = T(20));

}  // namespace cotreg::ag

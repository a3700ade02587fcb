// Inverted dropout with a seeded mask: training keeps each element with probability 1 - p and
// scales it by 1 / (1 - p); inference (training = false) or p = 0 is the identity.
#pragma once

#include <cstdint>

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

// The mask depends only on (seed, numel), drawn serially: identical for any thread count.
template <typename T>
TensorT<T> dropout(Tape& tape, const TensorT<T>& x, T p, uint64_t seed, bool training = true);

}  // namespace cotreg::ag

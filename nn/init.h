// Seeded initialisers (same bounds as torch.nn.init; values differ, the RNG is ours).
#pragma once

#include <cstdint>

#include "autograd/tensor.h"

namespace cotreg::nn {

// U(-b, b), b = gain * sqrt(3 / fan_in), gain = sqrt(2 / (1 + a^2)) (torch kaiming_uniform_,
// leaky_relu nonlinearity). a = sqrt(5) gives torch.nn.Linear's default b = 1 / sqrt(fan_in).
template <typename T>
ag::TensorT<T> kaiming_uniform(const ag::Shape& shape, int64_t fan_in, uint64_t seed, double a = 2.2360679774997896);

// U(-b, b), b = gain * sqrt(6 / (fan_in + fan_out)) (torch xavier_uniform_).
template <typename T>
ag::TensorT<T> xavier_uniform(const ag::Shape& shape, int64_t fan_in, int64_t fan_out, uint64_t seed, double gain = 1.0);

// Derives independent sub-seeds for the parameters of a model from one seed (splitmix64).
uint64_t seed_mix(uint64_t seed, uint64_t salt);

}  // namespace cotreg::nn

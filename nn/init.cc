#include "nn/init.h"

#include <cmath>

namespace cotreg::nn {

uint64_t seed_mix(uint64_t seed, uint64_t salt) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ULL * (salt + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

template <typename T>
ag::TensorT<T> kaiming_uniform(const ag::Shape& shape, int64_t fan_in, uint64_t seed, double a) {
  COTREG_CHECK(fan_in > 0, "kaiming_uniform: fan_in must be > 0");
  const double gain = std::sqrt(2.0 / (1.0 + a * a));
  const double b = gain * std::sqrt(3.0 / static_cast<double>(fan_in));
  return ag::TensorT<T>::uniform(shape, seed, T(-b), T(b));
}

template <typename T>
ag::TensorT<T> xavier_uniform(const ag::Shape& shape, int64_t fan_in, int64_t fan_out, uint64_t seed, double gain) {
  COTREG_CHECK(fan_in + fan_out > 0, "xavier_uniform: fan_in + fan_out must be > 0");
  const double b = gain * std::sqrt(6.0 / static_cast<double>(fan_in + fan_out));
  return ag::TensorT<T>::uniform(shape, seed, T(-b), T(b));
}

template ag::TensorT<float> kaiming_uniform<float>(const ag::Shape&, int64_t, uint64_t, double);
template ag::TensorT<double> kaiming_uniform<double>(const ag::Shape&, int64_t, uint64_t, double);
template ag::TensorT<float> xavier_uniform<float>(const ag::Shape&, int64_t, int64_t, uint64_t, double);
template ag::TensorT<double> xavier_uniform<double>(const ag::Shape&, int64_t, int64_t, uint64_t, double);

}  // namespace cotreg::nn

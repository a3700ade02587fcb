#include "autograd/ops/dropout.h"

#include <memory>
#include <random>
#include <vector>

namespace cotreg::ag {

template <typename T>
TensorT<T> dropout(Tape& tape, const TensorT<T>& x, T p, uint64_t seed, bool training) {
  check_contiguous(x, "dropout");
  COTREG_CHECK(p >= T(0) && p < T(1), "dropout: p must be in [0, 1), got " << p);
  TensorT<T> out = TensorT<T>::empty(x.shape);
  const int64_t n = x.numel();
  const T* px = x.data();
  T* po = out.data();
  if (!training || p == T(0)) {
    std::copy(px, px + n, po);
    tape.record("dropout", {x}, out, [x = x.grad_handle(), out = out.grad_handle()] {
      accumulate(x.grad_data(), out.grad_data(), x.numel());
    });
    return out;
  }
  // per-element factor: 0 or 1 / (1 - p)
  auto keep = std::make_shared<std::vector<T>>(n);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const T sc = T(1) / (T(1) - p);
  for (int64_t i = 0; i < n; ++i) (*keep)[i] = u(rng) >= p ? sc : T(0);
  for (int64_t i = 0; i < n; ++i) po[i] = px[i] * (*keep)[i];
  tape.record("dropout", {x}, out, [x = x.grad_handle(), out = out.grad_handle(), keep] {
    const T* g = out.grad_data();
    T* dx = x.grad_data();
    for (int64_t i = 0; i < x.numel(); ++i) dx[i] += g[i] * (*keep)[i];
  });
  return out;
}

template TensorT<float> dropout<float>(Tape&, const TensorT<float>&, float, uint64_t, bool);
template TensorT<double> dropout<double>(Tape&, const TensorT<double>&, double, uint64_t, bool);

}  // namespace cotreg::ag

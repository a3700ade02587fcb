#include "kpconv/max_pool.h"

#include <memory>
#include <vector>

namespace cotreg {

template <typename T>
ag::TensorT<T> kpconv_max_pool(ag::Tape& tape, const ag::TensorT<T>& feats, const NeighborTable& pools) {
  ag::check_contiguous(feats, "kpconv_max_pool");
  COTREG_CHECK(feats.ndim() == 2, "kpconv_max_pool: feats must be (M, C), got " << ag::shape_str(feats.shape));
  const int64_t M = feats.dim(0), C = feats.dim(1), N = pools.rows(), H = pools.cols();
  COTREG_CHECK(pools.index && pools.num_supports == M,
               "kpconv_max_pool: table shadow " << pools.num_supports << " does not match " << M << " rows");
  COTREG_CHECK(H >= 1, "kpconv_max_pool: empty neighbour rows");
  const int32_t* nb = pools.data();
  for (int64_t e = 0; e < N * H; ++e)
    COTREG_CHECK(nb[e] >= 0 && nb[e] <= M, "kpconv_max_pool: index " << nb[e] << " outside [0, " << M << "]");
  ag::TensorT<T> out = ag::TensorT<T>::empty({N, C});
  // argmax: (N, C) source row of each output, M = the shadow (no gradient).
  const bool grad = tape.needs_grad({feats});
  auto arg = std::make_shared<std::vector<int32_t>>(grad ? N * C : 0);
  const T* x = feats.data();
  T* y = out.data();
#pragma omp parallel for schedule(static)
  for (int64_t q = 0; q < N; ++q) {
    for (int64_t c = 0; c < C; ++c) {
      const int32_t j0 = nb[q * H];
      T best = j0 < M ? x[j0 * C + c] : T(0);
      int32_t best_j = j0;
      for (int64_t h = 1; h < H; ++h) {
        const int32_t j = nb[q * H + h];
        const T v = j < M ? x[j * C + c] : T(0);
        if (v > best) best = v, best_j = j;
      }
      y[q * C + c] = best;
      if (grad) (*arg)[q * C + c] = best_j;
    }
  }
  tape.record("kpconv_max_pool", {feats}, out, [feats, out, arg, N, M, C]() mutable {
    // Serial scatter in (q, c) order: deterministic; pooling is cheap next to the convolutions.
    const T* dy = out.grad_data();
    T* dx = feats.grad_data();
    for (int64_t i = 0; i < N * C; ++i) {
      const int32_t j = (*arg)[i];
      if (j < M) dx[j * C + i % C] += dy[i];
    }
  });
  return out;
}

template ag::TensorT<float> kpconv_max_pool<float>(ag::Tape&, const ag::TensorT<float>&, const NeighborTable&);
template ag::TensorT<double> kpconv_max_pool<double>(ag::Tape&, const ag::TensorT<double>&, const NeighborTable&);

}  // namespace cotreg

#include "kpconv/max_pool.h"

#include <algorithm>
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
  // Per output row, the neighbours in table order, each a whole row of C channels (contiguous,
  // vectorised): a later neighbour replaces the best only if strictly greater, so ties and NaN
  // keep the earlier one, channel by channel, as a per-channel scan over h would.
  std::vector<T> zeros(C, T(0));  // the shadow row
  auto row = [&](int32_t j) { return j < M ? x + int64_t(j) * C : zeros.data(); };
#pragma omp parallel for schedule(static)
  for (int64_t q = 0; q < N; ++q) {
    T* yq = y + q * C;
    const int32_t j0 = nb[q * H];
    std::copy(row(j0), row(j0) + C, yq);
    int32_t* aq = grad ? arg->data() + q * C : nullptr;
    if (aq) std::fill(aq, aq + C, j0);
    for (int64_t h = 1; h < H; ++h) {
      const int32_t j = nb[q * H + h];
      const T* v = row(j);
      if (aq) {
        for (int64_t c = 0; c < C; ++c) {
          const bool gt = v[c] > yq[c];
          yq[c] = gt ? v[c] : yq[c];
          aq[c] = gt ? j : aq[c];
        }
      } else {
        for (int64_t c = 0; c < C; ++c) yq[c] = v[c] > yq[c] ? v[c] : yq[c];
      }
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

#include "autograd/ops/matmul.h"

#include "autograd/gemm.h"

namespace cotreg::ag {

namespace {
// C (M,N) [+]= op(A) op(B); all contiguous row-major with the given logical shapes.
template <typename T>
void mm(bool ta, bool tb, int64_t M, int64_t N, int64_t K, const T* A, const T* B, T beta, T* C) {
  gemm<T>(ta, tb, M, N, K, T(1), A, ta ? M : K, B, tb ? K : N, beta, C, N);
}

template <typename T>
void check_mm_inputs(const TensorT<T>& a, const TensorT<T>& b, int nd, const char* op) {
  check_contiguous(a, op);
  check_contiguous(b, op);
  COTREG_CHECK(a.ndim() == nd && b.ndim() == nd,
               op << ": expects " << nd << "-D inputs, got " << shape_str(a.shape) << " and " << shape_str(b.shape));
  check_finite(a, op);
  check_finite(b, op);
}
}  // namespace

template <typename T>
TensorT<T> matmul(Tape& tape, const TensorT<T>& a, const TensorT<T>& b, bool trans_a, bool trans_b) {
  check_mm_inputs(a, b, 2, "matmul");
  const int64_t M = trans_a ? a.shape[1] : a.shape[0], K = trans_a ? a.shape[0] : a.shape[1];
  const int64_t Kb = trans_b ? b.shape[1] : b.shape[0], N = trans_b ? b.shape[0] : b.shape[1];
  COTREG_CHECK(K == Kb, "matmul: inner dimensions differ: " << shape_str(a.shape) << (trans_a ? "^T" : "") << " x "
                                                            << shape_str(b.shape) << (trans_b ? "^T" : ""));
  TensorT<T> out = TensorT<T>::empty({M, N});
  mm<T>(trans_a, trans_b, M, N, K, a.data(), b.data(), T(0), out.data());
  tape.record("matmul", {a, b}, out, [a, b, out = out.grad_handle(), trans_a, trans_b, M, N, K]() mutable {
    const T* g = out.grad_data();  // (M, N)
    bool fresh;
    // C = op(A) op(B): dop(A) = G op(B)^T, dop(B) = op(A)^T G; transposed back where needed.
    // beta = 0 writes a fresh gradient buffer, beta = 1 accumulates into an existing one.
    if (a.requires_grad()) {
      T* da = a.grad_data(&fresh);
      if (!trans_a) mm<T>(false, !trans_b, M, K, N, g, b.data(), T(!fresh), da);   // dA (M,K)
      else mm<T>(trans_b, true, K, M, N, b.data(), g, T(!fresh), da);             // dA (K,M) = op(B) G^T
    }
    if (b.requires_grad()) {
      T* db = b.grad_data(&fresh);
      if (!trans_b) mm<T>(!trans_a, false, K, N, M, a.data(), g, T(!fresh), db);   // dB (K,N)
      else mm<T>(true, trans_a, N, K, M, g, a.data(), T(!fresh), db);             // dB (N,K) = G^T op(A)
    }
  });
  return out;
}

template <typename T>
TensorT<T> bmm(Tape& tape, const TensorT<T>& a, const TensorT<T>& b, bool trans_a, bool trans_b) {
  check_mm_inputs(a, b, 3, "bmm");
  const int64_t B = a.shape[0];
  COTREG_CHECK(b.shape[0] == B, "bmm: batch sizes differ: " << shape_str(a.shape) << " vs " << shape_str(b.shape));
  const int64_t M = trans_a ? a.shape[2] : a.shape[1], K = trans_a ? a.shape[1] : a.shape[2];
  const int64_t Kb = trans_b ? b.shape[2] : b.shape[1], N = trans_b ? b.shape[1] : b.shape[2];
  COTREG_CHECK(K == Kb, "bmm: inner dimensions differ: " << shape_str(a.shape) << (trans_a ? "^T" : "") << " x "
                                                         << shape_str(b.shape) << (trans_b ? "^T" : ""));
  TensorT<T> out = TensorT<T>::empty({B, M, N});
  const int64_t sa = M * K, sb = K * N, so = M * N;
  for (int64_t i = 0; i < B; ++i) mm<T>(trans_a, trans_b, M, N, K, a.data() + i * sa, b.data() + i * sb, T(0), out.data() + i * so);
  tape.record("bmm", {a, b}, out, [a, b, out = out.grad_handle(), trans_a, trans_b, B, M, N, K]() mutable {
    const T* g = out.grad_data();
    const int64_t sa = M * K, sb = K * N, so = M * N;
    bool fa = false, fb = false;
    T* da = a.requires_grad() ? a.grad_data(&fa) : nullptr;
    T* db = b.requires_grad() ? b.grad_data(&fb) : nullptr;
    for (int64_t i = 0; i < B; ++i) {
      const T* gi = g + i * so;
      const T* ai = a.data() + i * sa;
      const T* bi = b.data() + i * sb;
      if (da) {
        if (!trans_a) mm<T>(false, !trans_b, M, K, N, gi, bi, T(!fa), da + i * sa);
        else mm<T>(trans_b, true, K, M, N, bi, gi, T(!fa), da + i * sa);
      }
      if (db) {
        if (!trans_b) mm<T>(!trans_a, false, K, N, M, ai, gi, T(!fb), db + i * sb);
        else mm<T>(true, trans_a, N, K, M, gi, ai, T(!fb), db + i * sb);
      }
    }
  });
  return out;
}

template <typename T>
TensorT<T> linear(Tape& tape, const TensorT<T>& x, const TensorT<T>& w, const TensorT<T>& bias) {
  check_mm_inputs(x, w, 2, "linear");
  const int64_t N = x.shape[0], In = x.shape[1], Out = w.shape[0];
  COTREG_CHECK(w.shape[1] == In, "linear: input has " << In << " features but weight is " << shape_str(w.shape));
  const bool has_bias = bias.defined();
  if (has_bias) {
    check_contiguous(bias, "linear");
    COTREG_CHECK(bias.shape == Shape({Out}), "linear: bias " << shape_str(bias.shape) << " for weight " << shape_str(w.shape));
  }
  TensorT<T> out = TensorT<T>::empty({N, Out});
  T* po = out.data();
  if (has_bias) {
    const T* pb = bias.data();
#pragma omp parallel for if (N * Out > 65536) schedule(static)
    for (int64_t i = 0; i < N; ++i)
      for (int64_t j = 0; j < Out; ++j) po[i * Out + j] = pb[j];
  }
  mm<T>(false, true, N, Out, In, x.data(), w.data(), has_bias ? T(1) : T(0), po);
  std::vector<TensorT<T>> inputs{x, w};
  if (has_bias) inputs.push_back(bias);
  tape.record("linear", inputs, out, [x, w, bias = bias.defined() ? bias.grad_handle() : bias,
                                    out = out.grad_handle(), N, In, Out, has_bias]() mutable {
    const T* g = out.grad_data();  // (N, Out)
    bool fresh;
    if (x.requires_grad()) {
      T* dx = x.grad_data(&fresh);
      mm<T>(false, false, N, In, Out, g, w.data(), T(!fresh), dx);  // dX = G W
    }
    if (w.requires_grad()) {
      T* dw = w.grad_data(&fresh);
      mm<T>(true, false, Out, In, N, g, x.data(), T(!fresh), dw);   // dW = G^T X
    }
    if (has_bias && bias.requires_grad()) {
      T* db = bias.grad_data();
      // Column sums of G; serial over rows keeps the summation order fixed.
      for (int64_t i = 0; i < N; ++i)
        for (int64_t j = 0; j < Out; ++j) db[j] += g[i * Out + j];
    }
  });
  return out;
}

#define COTREG_INSTANTIATE(T)                                                                   \
  template TensorT<T> matmul<T>(Tape&, const TensorT<T>&, const TensorT<T>&, bool, bool);       \
  template TensorT<T> bmm<T>(Tape&, const TensorT<T>&, const TensorT<T>&, bool, bool);          \
  template TensorT<T> linear<T>(Tape&, const TensorT<T>&, const TensorT<T>&, const TensorT<T>&);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag

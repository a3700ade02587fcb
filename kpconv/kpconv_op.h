// Rigid KPConv as raw kernels on contiguous buffers (Thomas et al. 2019, Eq. (1)-(3); the
// GeoTransformer/CoFiNet variant of peer-spec §1.3).
//
// For query q with neighbours j in N(q) (row q of the neighbour table; index M = shadow = none):
//   w_qjk  = max(0, 1 - |(s_j - q) - x_k| / sigma)                 linear influence
//   wf_qk  = sum_j w_qjk f_j                                        (K, Cin) per query
//   out_q  = scale_q * sum_k W_k^T wf_qk = scale_q * wf_q @ W        W: (K*Cin, Cout)
//   scale_q = 1 / max(1, #{j in N(q) : sum_c f_j[c] > 0})   if normalize (CoFiNet/GeoTransformer)
//           = 1                                              otherwise (original KPConv)
// The neighbour count is piecewise constant in f and treated as a constant by the backward
// (exactly what PyTorch autograd does with the peers' code).
//
// Fused and blocked: neither the (N, H, K, 3) differences, the (N, H, K) influences nor
// wf (N, K*Cin) are materialised. Queries are processed in blocks of B rows: wf of the block is
// built in a per-thread scratch (~256 KB) and multiplied by W (a GEMM) straight into out. The
// backward recomputes wf per block for dW (fixed chunks summed in order), and computes dfeats as
// a transposed convolution: per block of supports, a_jk = sum over the incidences (q, h) of j of
// w_qjk ds_q (gathered over the transposed neighbour table in (q, h) order), then a @ W^T.
// No atomics, no allocation inside loops, bit-identical results for any thread count. (Large
// fresh buffers cost more in page faults here than the recomputation: docs/kpconv.md.)
#pragma once

#include <cstdint>
#include <vector>

namespace cotreg {

template <typename T>
struct KpconvGeometry {
  const T* queries = nullptr;          // (N, 3)
  const T* supports = nullptr;         // (M, 3)
  const int32_t* neighbors = nullptr;  // (N, H), entries in [0, M]; M = shadow (no neighbour)
  const T* kernel_points = nullptr;    // (K, 3), relative to the query
  int64_t N = 0, M = 0, H = 0, K = 0;
  T sigma = 0;                         // influence extent (KP_extent x voxel)
  bool normalize = true;               // divide by the number of neighbours with positive feature sum
  // Throws cotreg::Error on null pointers, bad sizes, sigma <= 0, or a neighbour index outside
  // [0, M] (O(N*H) scan).
  void validate() const;
};

// Transposed neighbour table: for support j, the flattened slots e = q*H + h with
// neighbors[e] == j, in increasing e. offsets: (M + 1), slots: (#valid entries).
struct KpconvIncidence {
  std::vector<int64_t> offsets;
  std::vector<int64_t> slots;
};
template <typename T>
KpconvIncidence kpconv_incidence(const KpconvGeometry<T>& g);

// Forward. out: (N, Cout) overwritten; scale: (N) overwritten (keep it for the backward);
// feats: (M, Cin); weights: (K, Cin, Cout) = (K*Cin, Cout) row-major.
template <typename T>
void kpconv_forward(T* out, T* scale, const KpconvGeometry<T>& g, const T* feats, const T* weights,
                    int64_t Cin, int64_t Cout);

// Backward: ACCUMULATES (+=) into every non-null gradient buffer.
//   dfeats (M, Cin), dweights (K*Cin, Cout), dqueries (N, 3), dsupports (M, 3);
//   dout (N, Cout); scale from the forward; feats (M, Cin); weights (K*Cin, Cout).
// wf is recomputed block by block (cheaper here than storing (N, K*Cin) and faulting it in).
// Position gradients ignore the kinks of the influence (d = sigma) and use 0 at d = 0.
// `incidence` may be null (built internally when dfeats or dsupports is requested).
template <typename T>
void kpconv_backward(T* dfeats, T* dweights, T* dqueries, T* dsupports, const T* dout,
                     const T* scale, const KpconvGeometry<T>& g, const T* feats, const T* weights,
                     int64_t Cin, int64_t Cout, const KpconvIncidence* incidence = nullptr);

// Naive references straight from the formula (loops over q, j, k, c; double accumulation),
// for tests and benchmarks only. Same conventions as above (backward accumulates).
template <typename T>
void kpconv_forward_naive(T* out, const KpconvGeometry<T>& g, const T* feats, const T* weights,
                          int64_t Cin, int64_t Cout);
template <typename T>
void kpconv_backward_naive(T* dfeats, T* dweights, T* dqueries, T* dsupports, const T* dout,
                           const KpconvGeometry<T>& g, const T* feats, const T* weights,
                           int64_t Cin, int64_t Cout);

}  // namespace cotreg

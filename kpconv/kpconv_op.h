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
// Fused: the (N, H, K, 3) difference tensor and (N, H, K) influences are never materialised; the
// only intermediate is wf (N, K*Cin), kept by the forward for the weight gradient, and the
// product with W is one GEMM. Backward to features is a gather over the transposed neighbour
// table (each support sums its incidences in (q, h) order), so no atomics and bit-identical
// results for any thread count. OpenMP over points; buffers are allocated once per call.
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

// Step 1 of the forward. wf: (N, K*Cin) overwritten; scale: (N) overwritten; feats: (M, Cin).
template <typename T>
void kpconv_weighted_features(T* wf, T* scale, const KpconvGeometry<T>& g, const T* feats,
                              int64_t Cin);

// Full forward. out: (N, Cout) overwritten; wf, scale as above (keep them for the backward);
// weights: (K, Cin, Cout) = (K*Cin, Cout) row-major.
template <typename T>
void kpconv_forward(T* out, T* wf, T* scale, const KpconvGeometry<T>& g, const T* feats,
                    const T* weights, int64_t Cin, int64_t Cout);

// Backward: ACCUMULATES (+=) into every non-null gradient buffer.
//   dfeats (M, Cin), dweights (K*Cin, Cout), dqueries (N, 3), dsupports (M, 3);
//   dout (N, Cout); wf, scale from the forward; feats (M, Cin); weights (K*Cin, Cout).
// Position gradients ignore the kinks of the influence (d = sigma) and use 0 at d = 0.
// `incidence` may be null (built internally when dfeats or dsupports is requested).
template <typename T>
void kpconv_backward(T* dfeats, T* dweights, T* dqueries, T* dsupports, const T* dout, const T* wf,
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

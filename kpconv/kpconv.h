// The rigid KPConv as one autograd op (forward + backward fused, see kpconv_op.h for the
// formula and the raw kernels). Gradients flow to the features and the weights, and to the
// query / support positions when those require grad. Kernel points are a fixed tensor (part
// of the model, never trained: peer-spec §1.2).
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"
#include "kpconv/neighbor_table.h"

namespace cotreg {

struct KpconvOptions {
  double sigma = 0.05;     // influence extent KP_extent x voxel (3DMatch stage 0: 2 x 2.5 cm)
  bool normalize = true;   // CoFiNet/GeoTransformer: divide by #neighbours with feature sum > 0
  void validate() const;   // sigma > 0 and finite
};

// feats: (M, Cin); weights: (K, Cin, Cout); queries: (N, 3); supports: (M, 3);
// neighbors: (N, H) with shadow M; kernel_points: (K, 3). Returns (N, Cout).
// Throws cotreg::Error on shape mismatches, non-contiguous tensors or out-of-range neighbours.
template <typename T>
ag::TensorT<T> kpconv(ag::Tape& tape, const ag::TensorT<T>& feats, const ag::TensorT<T>& weights,
                      const ag::TensorT<T>& queries, const ag::TensorT<T>& supports,
                      const NeighborTable& neighbors, const ag::TensorT<T>& kernel_points,
                      const KpconvOptions& options);

}  // namespace cotreg

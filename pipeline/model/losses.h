// COTReg training losses (paper Sec. 3.5, "Loss functions"), built from autograd primitives so
// every gradient is the tape's. Templated on the scalar: float for training, double for
// gradchecks (tests/pipeline/model/losses_test.cc).
//
// Circle loss: the form the peers' code runs (peer-spec §4.1, docs/decisions.md "Losses"):
//   w+_ij = max(0, D_ij - O_p) * s_ij  on positives,  w-_ij = max(0, O_n - D_ij)  on negatives
//   (detached, as in GeoTransformer/Predator), and per row i
//   l_i = softplus( LSE_j gamma (D_ij - Dp) w+_ij  +  LSE_j gamma (Dn - D_ij) w-_ij ) / gamma,
//   loss = 1/2 (mean over rows with >= 1 positive and >= 1 negative  +  same over columns).
// s_ij is the positive's weight: the patch overlap ratio r for the coarse loss (the paper's
// "overlap-weighted" circle loss), 1 for the fine loss.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "autograd/tape.h"
#include "autograd/tensor.h"
#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

struct CircleLossOptions {
  double pos_margin = 0.1;   // Δp (paper)
  double neg_margin = 1.4;   // Δn (paper)
  double pos_optimal = 0.1;  // O_p
  double neg_optimal = 1.4;  // O_n
  double log_scale = 24.0;   // γ (GeoTransformer's 3DMatch value; 40 for KITTI)
  void validate() const;
};

struct CircleLossResult {
  int64_t rows_used = 0;  // rows with >= 1 positive and >= 1 negative
  int64_t cols_used = 0;
};

// dist: (N, M) feature distances (e.g. cdist of L2-normalised features, in [0, 2]).
// pos_weight: (N, M) row-major, > 0 marks a positive and is its weight s_ij; neg: (N, M), 1 marks
// a negative. A pair may be neither (the "safe" band between r_p and r_n). Returns a scalar
// (shape ()), 0 with no gradient path when no row and no column is usable.
template <typename T>
ag::TensorT<T> circle_loss(ag::Tape& tape, const ag::TensorT<T>& dist, const std::vector<T>& pos_weight,
                           const std::vector<uint8_t>& neg, const CircleLossOptions& opts,
                           CircleLossResult* info = nullptr);

// The loss for given (already detached) weights: logits+ = (D - Δp) ⊙ wp, logits- = (Δn - D) ⊙ wn,
// with γ folded into wp, wn; entries with is_pos / is_neg = 0 are masked out. circle_loss calls
// this after computing the weights; exposed so the gradient can be gradchecked with the
// weights held fixed (they are constants of the backward pass by design).
template <typename T>
ag::TensorT<T> circle_loss_weighted(ag::Tape& tape, const ag::TensorT<T>& dist, const std::vector<T>& wp,
                                    const std::vector<T>& wn, const std::vector<uint8_t>& is_pos,
                                    const std::vector<uint8_t>& is_neg, const CircleLossOptions& opts,
                                    CircleLossResult* info = nullptr);

// The labels of one circle loss over an (N, M) grid, row-major, in circle_loss's convention:
// pos_weight > 0 marks a positive and is its weight, neg = 1 a negative, neither = ignored.
struct CircleLabels {
  std::vector<float> pos_weight;
  std::vector<uint8_t> neg;
};

// Coarse labels (Sec. 3.5; docs/decisions.md, "Losses") from the patch overlap ratios
// ratio_pq: (Ns, Ms) and ratio_qp: (Ms, Ns): with the symmetric overlap o = (ratio_pq + ratio_qp^T)
// / 2, superpoint pair (i, j) is a positive of weight o_ij when o_ij >= pos_overlap (the paper's
// 10 %), a negative when o_ij == 0, and ignored in between.
CircleLabels coarse_circle_labels(const Eigen::MatrixXf& ratio_pq, const Eigen::MatrixXf& ratio_qp, double pos_overlap);

// Fine labels of one patch pair: moved: the source points under the ground truth, tgt: the target
// points, P / Q: the two patches' point indices. (a, b) is a positive (weight 1) when
// |moved_P[a] - tgt_Q[b]| < pos_radius (r_p), a negative when > neg_radius (r_n), else ignored.
// Throws cotreg::Error for an index outside its cloud or pos_radius > neg_radius.
CircleLabels fine_circle_labels(PointsCRef moved, const std::vector<int32_t>& P, PointsCRef tgt,
                                const std::vector<int32_t>& Q, double pos_radius, double neg_radius);

// Mean binary cross-entropy from logits x and labels y in [0, 1] (soft labels allowed):
// mean_i softplus(x_i) - y_i x_i  (= -[y log σ(x) + (1 - y) log(1 - σ(x))], stable for any x).
template <typename T>
ag::TensorT<T> bce_with_logits(ag::Tape& tape, const ag::TensorT<T>& logits, const std::vector<T>& labels);

}  // namespace cotreg

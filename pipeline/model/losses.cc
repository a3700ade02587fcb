#include "pipeline/model/losses.h"

#include <algorithm>
#include <cmath>

#include "autograd/ops.h"
#include "common/check.h"

namespace cotreg {

using ag::Tape;
using ag::TensorT;

void CircleLossOptions::validate() const {
  COTREG_CHECK(std::isfinite(pos_margin) && std::isfinite(neg_margin) && pos_margin < neg_margin,
               "CircleLossOptions: need pos_margin < neg_margin, got " << pos_margin << ", " << neg_margin);
  COTREG_CHECK(std::isfinite(pos_optimal) && std::isfinite(neg_optimal),
               "CircleLossOptions: pos_optimal/neg_optimal must be finite");
  COTREG_CHECK(log_scale > 0 && std::isfinite(log_scale),
               "CircleLossOptions: log_scale must be > 0, got " << log_scale);
}

namespace {

// Masked logits -> LSE along `axis` of an (N, M) tensor. Entries with mask 0 are set to a large
// negative value (as the peers' ±1e5 masking), so they carry no weight and no gradient.
template <typename T>
TensorT<T> masked_lse(Tape& tape, const TensorT<T>& logits, const std::vector<uint8_t>& keep, int axis) {
  std::vector<uint8_t> drop(keep.size());
  for (size_t k = 0; k < keep.size(); ++k) drop[k] = keep[k] ? 0 : 1;
  const ag::Mask mask = ag::Mask::from_vector(logits.shape, std::move(drop));
  return ag::logsumexp(tape, ag::masked_fill(tape, logits, mask, T(-1e5)), axis);
}

// The 1/2 * mean of softplus(lse_pos + lse_neg)/γ over the usable entries of one axis.
template <typename T>
TensorT<T> side_loss(Tape& tape, const TensorT<T>& lse_pos, const TensorT<T>& lse_neg,
                     const std::vector<int64_t>& usable, T gamma) {
  const TensorT<T> sp = ag::softplus(tape, ag::add(tape, lse_pos, lse_neg));
  const ag::Index idx = ag::Index::from_vector({static_cast<int64_t>(usable.size())}, usable);
  const TensorT<T> picked = ag::index_select(tape, ag::reshape(tape, sp, {sp.numel(), 1}), idx);
  return ag::scale(tape, ag::mean_all(tape, picked), T(0.5) / gamma);
}

}  // namespace

template <typename T>
TensorT<T> circle_loss_weighted(Tape& tape, const TensorT<T>& dist, const std::vector<T>& wp,
                                const std::vector<T>& wn, const std::vector<uint8_t>& is_pos,
                                const std::vector<uint8_t>& is_neg, const CircleLossOptions& o,
                                CircleLossResult* info) {
  o.validate();
  COTREG_CHECK(dist.ndim() == 2, "circle_loss: dist must be (N, M), got " << ag::shape_str(dist.shape));
  ag::check_contiguous(dist, "circle_loss");
  const int64_t n = dist.shape[0], m = dist.shape[1];
  const size_t nm = static_cast<size_t>(n * m);
  COTREG_CHECK(wp.size() == nm && wn.size() == nm && is_pos.size() == nm && is_neg.size() == nm,
               "circle_loss: weights and masks must have N*M = " << nm << " entries");
  std::vector<int64_t> row_pos(n, 0), row_neg(n, 0), col_pos(m, 0), col_neg(m, 0);
  for (int64_t i = 0; i < n; ++i) {
    for (int64_t j = 0; j < m; ++j) {
      row_pos[i] += is_pos[i * m + j];
      col_pos[j] += is_pos[i * m + j];
      row_neg[i] += is_neg[i * m + j];
      col_neg[j] += is_neg[i * m + j];
    }
  }
  std::vector<int64_t> rows, cols;
  for (int64_t i = 0; i < n; ++i)
    if (row_pos[i] > 0 && row_neg[i] > 0) rows.push_back(i);
  for (int64_t j = 0; j < m; ++j)
    if (col_pos[j] > 0 && col_neg[j] > 0) cols.push_back(j);
  if (info) {
    info->rows_used = static_cast<int64_t>(rows.size());
    info->cols_used = static_cast<int64_t>(cols.size());
  }
  if (rows.empty() && cols.empty()) return TensorT<T>::scalar(T(0));

  const T gamma = static_cast<T>(o.log_scale);
  const TensorT<T> Wp = TensorT<T>::from_vector(dist.shape, wp);
  const TensorT<T> Wn = TensorT<T>::from_vector(dist.shape, wn);
  const TensorT<T> lp = ag::mul(tape, ag::add_scalar(tape, dist, static_cast<T>(-o.pos_margin)), Wp);
  const TensorT<T> ln = ag::mul(tape, ag::add_scalar(tape, ag::neg(tape, dist), static_cast<T>(o.neg_margin)), Wn);

  TensorT<T> total;
  bool have = false;
  if (!rows.empty()) {
    total = side_loss(tape, masked_lse(tape, lp, is_pos, 1), masked_lse(tape, ln, is_neg, 1), rows, gamma);
    have = true;
  }
  if (!cols.empty()) {
    TensorT<T> c = side_loss(tape, masked_lse(tape, lp, is_pos, 0), masked_lse(tape, ln, is_neg, 0), cols, gamma);
    total = have ? ag::add(tape, total, c) : c;
  }
  return total;
}

template <typename T>
TensorT<T> circle_loss(Tape& tape, const TensorT<T>& dist, const std::vector<T>& pos_weight,
                       const std::vector<uint8_t>& neg, const CircleLossOptions& o, CircleLossResult* info) {
  o.validate();
  COTREG_CHECK(dist.ndim() == 2, "circle_loss: dist must be (N, M), got " << ag::shape_str(dist.shape));
  ag::check_contiguous(dist, "circle_loss");
  const int64_t n = dist.shape[0], m = dist.shape[1];
  COTREG_CHECK(static_cast<int64_t>(pos_weight.size()) == n * m && static_cast<int64_t>(neg.size()) == n * m,
               "circle_loss: masks must have N*M = " << n * m << " entries, got " << pos_weight.size()
                                                     << " and " << neg.size());
  // Detached weights from the current distances (γ folded in).
  const T gamma = static_cast<T>(o.log_scale);
  std::vector<T> wp(n * m, T(0)), wn(n * m, T(0));
  std::vector<uint8_t> is_pos(n * m, 0), is_neg(n * m, 0);
  const T* d = dist.data();
  for (int64_t k = 0; k < n * m; ++k) {
    COTREG_CHECK(std::isfinite(static_cast<double>(d[k])),
                 "circle_loss: non-finite distance at (" << k / m << ", " << k % m << ")");
    if (pos_weight[k] > T(0)) {
      is_pos[k] = 1;
      wp[k] = std::max(T(0), d[k] - static_cast<T>(o.pos_optimal)) * pos_weight[k] * gamma;
    } else if (neg[k]) {
      is_neg[k] = 1;
      wn[k] = std::max(T(0), static_cast<T>(o.neg_optimal) - d[k]) * gamma;
    }
  }
  return circle_loss_weighted(tape, dist, wp, wn, is_pos, is_neg, o, info);
}

CircleLabels coarse_circle_labels(const Eigen::MatrixXf& ratio_pq, const Eigen::MatrixXf& ratio_qp, double pos_overlap) {
  COTREG_CHECK(ratio_qp.rows() == ratio_pq.cols() && ratio_qp.cols() == ratio_pq.rows(),
               "coarse_circle_labels: ratio_pq is " << ratio_pq.rows() << "x" << ratio_pq.cols() << ", ratio_qp "
                                                    << ratio_qp.rows() << "x" << ratio_qp.cols());
  COTREG_CHECK(pos_overlap > 0 && pos_overlap <= 1, "coarse_circle_labels: pos_overlap must be in (0, 1], got " << pos_overlap);
  const Eigen::Index ns = ratio_pq.rows(), ms = ratio_pq.cols();
  const Eigen::MatrixXf o = 0.5f * (ratio_pq + ratio_qp.transpose());
  CircleLabels l;
  l.pos_weight.assign(static_cast<size_t>(ns * ms), 0.0f);
  l.neg.assign(static_cast<size_t>(ns * ms), 0);
  for (Eigen::Index i = 0; i < ns; ++i)
    for (Eigen::Index j = 0; j < ms; ++j) {
      const float r = o(i, j);
      if (r >= pos_overlap) l.pos_weight[i * ms + j] = r;
      else if (r == 0.0f) l.neg[i * ms + j] = 1;
    }
  return l;
}

CircleLabels fine_circle_labels(PointsCRef moved, const std::vector<int32_t>& P, PointsCRef tgt,
                                const std::vector<int32_t>& Q, double pos_radius, double neg_radius) {
  COTREG_CHECK(pos_radius > 0 && pos_radius <= neg_radius,
               "fine_circle_labels: need 0 < pos_radius <= neg_radius, got " << pos_radius << ", " << neg_radius);
  for (int32_t a : P)
    COTREG_CHECK(a >= 0 && a < moved.rows(), "fine_circle_labels: source index " << a << " outside [0, " << moved.rows() << ")");
  for (int32_t b : Q)
    COTREG_CHECK(b >= 0 && b < tgt.rows(), "fine_circle_labels: target index " << b << " outside [0, " << tgt.rows() << ")");
  const float rp2 = static_cast<float>(pos_radius * pos_radius);
  const float rn2 = static_cast<float>(neg_radius * neg_radius);
  CircleLabels l;
  l.pos_weight.assign(P.size() * Q.size(), 0.0f);
  l.neg.assign(P.size() * Q.size(), 0);
  for (size_t a = 0; a < P.size(); ++a)
    for (size_t b = 0; b < Q.size(); ++b) {
      const float d2 = (moved.row(P[a]) - tgt.row(Q[b])).squaredNorm();
      if (d2 < rp2) l.pos_weight[a * Q.size() + b] = 1.0f;
      else if (d2 > rn2) l.neg[a * Q.size() + b] = 1;
    }
  return l;
}

template <typename T>
TensorT<T> bce_with_logits(Tape& tape, const TensorT<T>& logits, const std::vector<T>& labels) {
  ag::check_contiguous(logits, "bce_with_logits");
  COTREG_CHECK(logits.numel() > 0, "bce_with_logits: empty input");
  COTREG_CHECK(static_cast<int64_t>(labels.size()) == logits.numel(),
               "bce_with_logits: " << labels.size() << " labels for " << logits.numel() << " logits");
  for (T y : labels) COTREG_CHECK(y >= T(0) && y <= T(1), "bce_with_logits: label " << y << " outside [0, 1]");
  const TensorT<T> y = TensorT<T>::from_vector(logits.shape, labels);
  return ag::mean_all(tape, ag::sub(tape, ag::softplus(tape, logits), ag::mul(tape, y, logits)));
}

template TensorT<float> circle_loss(Tape&, const TensorT<float>&, const std::vector<float>&,
                                    const std::vector<uint8_t>&, const CircleLossOptions&, CircleLossResult*);
template TensorT<double> circle_loss(Tape&, const TensorT<double>&, const std::vector<double>&,
                                     const std::vector<uint8_t>&, const CircleLossOptions&, CircleLossResult*);
template TensorT<float> circle_loss_weighted(Tape&, const TensorT<float>&, const std::vector<float>&,
                                             const std::vector<float>&, const std::vector<uint8_t>&,
                                             const std::vector<uint8_t>&, const CircleLossOptions&, CircleLossResult*);
template TensorT<double> circle_loss_weighted(Tape&, const TensorT<double>&, const std::vector<double>&,
                                              const std::vector<double>&, const std::vector<uint8_t>&,
                                              const std::vector<uint8_t>&, const CircleLossOptions&, CircleLossResult*);
template TensorT<float> bce_with_logits(Tape&, const TensorT<float>&, const std::vector<float>&);
template TensorT<double> bce_with_logits(Tape&, const TensorT<double>&, const std::vector<double>&);

}  // namespace cotreg

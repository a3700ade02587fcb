#include "pipeline/model/cotreg.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <map>
#include <numeric>
#include <sstream>

#include "autograd/ops.h"
#include "common/check.h"
#include "common/memory.h"
#include "common/parallel.h"
#include "common/rng.h"
#include "nn/init.h"
#include "ot/costs.h"
#include "ot/coupled.h"
#include "ot/extract.h"
#include "pipeline/model/patches.h"
#include "pipeline/model/rotation_search.h"
#include "pipeline/train/supervision.h"

namespace cotreg {

using ag::Tape;
using ag::Tensor;

// ---------------------------------------------------------------- config

namespace {
// The backbone widths the model needs: the decoder takes [F | mu] (b + 1) and emits the 32-d
// descriptor plus one overlap logit.
BackboneConfig derived_backbone(const CotregConfig& c) {
  BackboneConfig b = c.backbone;
  b.out_feats = c.descriptor_dim + 1;
  b.decoder_in = b.bottleneck + 1;
  return b;
}
}  // namespace

void CotregConfig::validate() const {
  derived_backbone(*this).validate();
  COTREG_CHECK(descriptor_dim > 0, "config: descriptor_dim must be > 0, got " << descriptor_dim);
  COTREG_CHECK(heads > 0 && backbone.bottleneck % heads == 0,
               "config: heads (" << heads << ") must divide backbone.bottleneck (" << backbone.bottleneck << ")");
  COTREG_CHECK(pe_k >= 0, "config: pe_k must be >= 0, got " << pe_k);
  COTREG_CHECK(!attention.empty(), "config: attention needs at least one layer");
  coarse_ot.validate();
  fine_ot.validate();
  COTREG_CHECK(lambda >= 0 && lambda <= 1, "config: lambda must be in [0, 1], got " << lambda);
  COTREG_CHECK(patch_k > 0, "config: patch_k must be > 0, got " << patch_k);
  try {
    rotation_group_parse(rotation_search);
  } catch (const Error& e) {
    throw Error(std::string("config: rotation_search: ") + e.what());
  }
  COTREG_CHECK(overlap_radius > 0 && pos_radius > 0 && neg_radius >= pos_radius,
               "config: need overlap_radius > 0 and 0 < pos_radius <= neg_radius, got "
                   << overlap_radius << ", " << pos_radius << ", " << neg_radius);
  COTREG_CHECK(coarse_pos_overlap > 0 && coarse_pos_overlap <= 1,
               "config: coarse_pos_overlap must be in (0, 1], got " << coarse_pos_overlap);
  COTREG_CHECK(train_coarse_samples > 0, "config: train_coarse_samples must be > 0");
  coarse_circle.validate();
  fine_circle.validate();
}

CotregConfig CotregConfig::threedmatch() { return CotregConfig{}; }

CotregConfig CotregConfig::cpu_small() {
  CotregConfig c;
  c.name = "cpu-small";
  c.backbone = BackboneConfig::cpu_half_5cm();
  c.patch_k = 32;
  c.train_coarse_samples = 64;
  // 5 cm points: the 3DMatch radii scaled with the voxel (r_o = r_p = 1.5 voxels, r_n = 4 voxels).
  c.overlap_radius = 0.075;
  c.pos_radius = 0.075;
  c.neg_radius = 0.20;
  return c;
}

// ---------------------------------------------------------------- model

CotregModel cotreg_model_make(const CotregConfig& config, KernelInit init) {
  config.validate();
  CotregModel m;
  m.config = config;
  BackboneConfig b = derived_backbone(config);
  b.seed = nn::seed_mix(config.seed, 10);
  m.config.backbone = b;
  m.backbone = backbone_make(b, init);
  m.pe = positional_encoding_init<float>(b.bottleneck, config.pe_k, nn::seed_mix(config.seed, 11));
  m.attention = overlap_attention_init<float>(b.bottleneck, config.heads, config.attention, nn::seed_mix(config.seed, 12));
  return m;
}

nn::NamedParams cotreg_model_parameters(const CotregModel& model) {
  nn::NamedParams p;
  for (const auto& [name, t] : backbone_parameters(model.backbone)) p.add("backbone." + name, t);
  positional_encoding_params(model.pe, "pe.", p);
  overlap_attention_params(model.attention, "attention.", p);
  return p;
}

nn::NamedParams cotreg_model_buffers(const CotregModel& model) {
  nn::NamedParams p;
  for (const auto& [name, t] : backbone_buffers(model.backbone)) p.add("buffer.backbone." + name, t);
  return p;
}

// ---------------------------------------------------------------- forward

namespace {
PointsF rows_of(const Tensor& t, int64_t start, int64_t count) {
  ag::check_contiguous(t, "rows_of");
  return Eigen::Map<const PointsF>(t.data() + start * 3, count, 3);
}

void check_cloud(const PointsF& c, const std::string& what, const char* side) {
  if (c.rows() == 0) throw Error(what + ": the " + side + " cloud is empty");
  if (!c.allFinite()) throw Error(what + ": the " + side + " cloud has NaN/Inf coordinates");
}
}  // namespace

double cotreg_coarse_bytes(int64_t ns_src, int64_t ns_tgt) {
  const double n = double(ns_src), m = double(ns_tgt);
  return ot::coupled_ot_workspace_bytes<double>(ns_src, ns_tgt) + 8.0 * (n * m + n * n + m * m);  // + Cpq, Cp, Cq
}

CotregForward cotreg_forward(Tape& tape, const CotregModel& model, const PointsF& src, const PointsF& tgt,
                             const std::string& what, const PyramidCloud* tgt_part, double memory_budget) {
  check_cloud(src, what, "source");
  check_cloud(tgt, what, "target");
  const CotregConfig& c = model.config;
  CotregForward f;
  if (tgt_part) {
    COTREG_CHECK(!tgt_part->points.empty() && tgt_part->points[0].rows() == tgt.rows() &&
                     std::equal(tgt.data(), tgt.data() + tgt.size(), tgt_part->points[0].data()),
                 what << ": the target's pyramid part was built from another cloud");
    const PyramidCloud src_part = with_context(what + ": the source", [&] { return kpconv_pyramid_cloud(src, c.backbone.pyramid); });
    f.pyramid = kpconv_pyramid_stack({&src_part, tgt_part}, c.backbone.pyramid);
  } else {
    f.pyramid = with_context(what, [&] { return kpconv_pyramid_build({src, tgt}, c.backbone.pyramid); });
  }
  const PyramidStage& s0 = f.pyramid.stages.front();
  const PyramidStage& sl = f.pyramid.stages.back();
  f.n_src = s0.lengths[0];
  f.n_tgt = s0.lengths[1];
  f.ns_src = sl.lengths[0];
  f.ns_tgt = sl.lengths[1];
  const double need = cotreg_coarse_bytes(f.ns_src, f.ns_tgt);
  const double budget = memory_budget > 0 ? memory_budget : memory_available_bytes();
  if (need > budget) {
    std::ostringstream os;
    os << std::fixed << std::setprecision(1) << what << ": " << f.ns_src << " and " << f.ns_tgt
       << " superpoints: the coarse level would need about " << need / double(1 << 30)
       << " GiB, more than the " << budget / double(1 << 30)
       << " GiB budget (the memory this process may use, over the passes run at once); are the "
          "clouds in the "
          "model's units? Its superpoints are "
       << c.backbone.pyramid.voxel(c.backbone.pyramid.num_stages - 1) << " m apart (first voxel "
       << std::setprecision(3) << c.backbone.pyramid.first_voxel
       << " m; `cotreg register --data-voxel V` shows it data of voxel V at that scale)";
    throw Error(os.str());
  }
  f.src_points = rows_of(s0.points, 0, f.n_src);
  f.tgt_points = rows_of(s0.points, f.n_src, f.n_tgt);
  f.src_nodes = rows_of(sl.points, 0, f.ns_src);
  f.tgt_nodes = rows_of(sl.points, f.ns_src, f.ns_tgt);

  const Tensor input = Tensor::full({f.n_src + f.n_tgt, c.backbone.in_feats}, 1.0f);
  BackboneEncoding enc = backbone_encode(tape, model.backbone, f.pyramid, input);
  Tensor fp = ag::slice(tape, enc.coarse, 0, 0, f.ns_src);                  // (Ns, b)
  Tensor fq = ag::slice(tape, enc.coarse, 0, f.ns_src, f.ns_src + f.ns_tgt);  // (Ms, b)
  if (c.positional_encoding) {  // F^0 = f + f_pos (Eq. 15-16)
    fp = ag::add(tape, fp, positional_encoding_forward(tape, model.pe, positional_geometry(f.src_nodes.data(), f.ns_src, c.pe_k)));
    fq = ag::add(tape, fq, positional_encoding_forward(tape, model.pe, positional_geometry(f.tgt_nodes.data(), f.ns_tgt, c.pe_k)));
  }
  overlap_attention_forward(tape, model.attention, fp, fq);
  f.node_feats_src = fp;
  f.node_feats_tgt = fq;
  f.node_logits_src = overlap_score_logits(tape, model.attention, fp);  // (Ns, 1), Eq. 17
  f.node_logits_tgt = overlap_score_logits(tape, model.attention, fq);
  // Decoder input [F | mu] (Sec. 3.6 "Decoder").
  const Tensor mu = ag::sigmoid(tape, ag::concat(tape, {f.node_logits_src, f.node_logits_tgt}, 0));
  const Tensor dec_in = ag::concat(tape, {ag::concat(tape, {fp, fq}, 0), mu}, 1);
  const Tensor out = backbone_decode(tape, model.backbone, f.pyramid, dec_in, enc.stage_feats);  // (n, 33)
  f.point_feats = ag::l2_normalize(tape, ag::slice(tape, out, 1, 0, c.descriptor_dim));
  f.point_logits = ag::slice(tape, out, 1, c.descriptor_dim, c.descriptor_dim + 1);
  return f;
}

// ---------------------------------------------------------------- losses

namespace {
std::vector<float> sigmoid_of(const Tensor& logits) {
  std::vector<float> p(logits.numel());
  for (int64_t i = 0; i < logits.numel(); ++i) p[i] = 1.0f / (1.0f + std::exp(-logits.data()[i]));
  return p;
}

ag::Index index_of(const std::vector<int32_t>& rows, int64_t offset) {
  std::vector<int64_t> v(rows.size());
  for (size_t k = 0; k < rows.size(); ++k) v[k] = rows[k] + offset;
  const int64_t n = static_cast<int64_t>(v.size());  // before the move: argument order is unspecified
  return ag::Index::from_vector({n}, std::move(v));
}

double value_of(const Tensor& t) { return static_cast<double>(t.data()[0]); }
}  // namespace

Tensor cotreg_loss(Tape& tape, const CotregModel& model, const CotregForward& f, const Transform& T, uint64_t seed,
                   CotregLossParts* parts) {
  const CotregConfig& c = model.config;
  COTREG_CHECK(transform_is_rigid(T, kLossRigidTolerance),
               "cotreg_loss: the ground-truth transform is not rigid (deviation "
                   << transform_rigid_deviation(T) << ", allowed " << kLossRigidTolerance << ")");
  const Patches ps = patches_partition(f.src_points, f.src_nodes);
  const Patches pt = patches_partition(f.tgt_points, f.tgt_nodes);
  const PatchOverlap po = patch_overlap(f.src_points, ps, f.tgt_points, pt, T, c.pos_radius);
  const int64_t ms = f.ns_tgt;

  // L_C: coarse overlap-weighted circle loss on the superpoint features.
  const CircleLabels coarse = coarse_circle_labels(po.ratio_pq, po.ratio_qp, c.coarse_pos_overlap);
  std::vector<std::pair<int, int>> positives;
  for (size_t k = 0; k < coarse.pos_weight.size(); ++k)
    if (coarse.pos_weight[k] > 0) positives.emplace_back(static_cast<int>(k / ms), static_cast<int>(k % ms));
  const int n_positives = static_cast<int>(positives.size());
  const Tensor D = ag::cdist(tape, ag::l2_normalize(tape, f.node_feats_src), ag::l2_normalize(tape, f.node_feats_tgt));
  const Tensor l_c = circle_loss(tape, D, coarse.pos_weight, coarse.neg, c.coarse_circle);

  // L_CO: BCE of the superpoint overlap scores against patch visibility (Eq. 22).
  const OverlapLabels pl = overlap_labels(f.src_points, f.tgt_points, T, c.overlap_radius);
  const Tensor l_co = ag::scale(
      tape, ag::add(tape, bce_with_logits(tape, f.node_logits_src, patch_visibility(ps, pl.source)),
                    bce_with_logits(tape, f.node_logits_tgt, patch_visibility(pt, pl.target))),
      0.5f);

  // L_F, L_FO on up to train_coarse_samples ground-truth coarse correspondences.
  Rng rng(seed);
  const size_t n_take = std::min<size_t>(positives.size(), static_cast<size_t>(c.train_coarse_samples));
  for (size_t k = 0; k < n_take; ++k) std::swap(positives[k], positives[k + rng.below(positives.size() - k)]);
  positives.resize(n_take);
  std::sort(positives.begin(), positives.end());

  const std::vector<float> prob = sigmoid_of(f.point_logits);  // detached, for truncation
  const PointsF moved = transform_points(T, f.src_points);
  Tensor l_f_sum;
  std::vector<double> fine_each;
  int fine_pairs = 0;
  std::vector<int32_t> bce_rows;
  std::vector<float> bce_labels;
  for (const auto& [i, j] : positives) {
    const std::vector<int32_t> P = patch_truncate(ps.members[i], prob.data(), c.patch_k);
    const std::vector<int32_t> Q = patch_truncate(pt.members[j], prob.data() + f.n_src, c.patch_k);
    if (P.empty() || Q.empty()) continue;
    const CircleLabels fine = fine_circle_labels(moved, P, f.tgt_points, Q, c.pos_radius, c.neg_radius);
    for (int32_t a : P) {
      bce_rows.push_back(a);
      bce_labels.push_back(pl.source[a]);
    }
    for (int32_t b : Q) {
      bce_rows.push_back(static_cast<int32_t>(b + f.n_src));
      bce_labels.push_back(pl.target[b]);
    }
    const Tensor fi = ag::index_select(tape, f.point_feats, index_of(P, 0));
    const Tensor fj = ag::index_select(tape, f.point_feats, index_of(Q, f.n_src));
    CircleLossResult info;
    const Tensor lp = circle_loss(tape, ag::cdist(tape, fi, fj), fine.pos_weight, fine.neg, c.fine_circle, &info);
    if (info.rows_used + info.cols_used == 0) continue;
    l_f_sum = fine_pairs == 0 ? lp : ag::add(tape, l_f_sum, lp);
    fine_each.push_back(value_of(lp));
    ++fine_pairs;
  }
  Tensor total = ag::add(tape, l_c, l_co);
  double lf = 0, lfo = 0;
  if (fine_pairs > 0) {
    const Tensor l_f = ag::scale(tape, l_f_sum, 1.0f / static_cast<float>(fine_pairs));
    lf = value_of(l_f);
    total = ag::add(tape, total, l_f);
  }
  if (!bce_rows.empty()) {
    const Tensor logits = ag::index_select(tape, f.point_logits, index_of(bce_rows, 0));
    const Tensor l_fo = bce_with_logits(tape, logits, bce_labels);
    lfo = value_of(l_fo);
    total = ag::add(tape, total, l_fo);
  }
  if (parts) {
    parts->coarse_circle = value_of(l_c);
    parts->coarse_bce = value_of(l_co);
    parts->fine_circle = lf;
    parts->fine_bce = lfo;
    parts->total = value_of(total);
    parts->coarse_positive_pairs = n_positives;
    parts->coarse_sampled_pairs = static_cast<int>(n_take);
    parts->fine_pairs = fine_pairs;
    parts->fine_circle_each = std::move(fine_each);
  }
  return total;
}

// ---------------------------------------------------------------- inference

const char* matcher_name(Matcher m) {
  switch (m) {
    case Matcher::kCoupledOt: return "cot";
    case Matcher::kMutualNn: return "mnn";
    case Matcher::kCoupledOtPointwise: return "cot-pm";
    case Matcher::kCoarseOtFineMnn: return "cot-mnn";
    case Matcher::kCoarseMnnFineOt: return "mnn-cot";
  }
  return "?";
}

Matcher matcher_parse(const std::string& name) {
  if (name == "cot") return Matcher::kCoupledOt;
  if (name == "mnn") return Matcher::kMutualNn;
  if (name == "cot-pm") return Matcher::kCoupledOtPointwise;
  if (name == "cot-mnn") return Matcher::kCoarseOtFineMnn;
  if (name == "mnn-cot") return Matcher::kCoarseMnnFineOt;
  throw Error("unknown matcher '" + name + "' (expected cot, mnn, cot-pm, cot-mnn or mnn-cot)");
}

const char* fine_extraction_name(FineExtraction e) { return e == FineExtraction::kMutual ? "mutual" : "union"; }

FineExtraction fine_extraction_parse(const std::string& name) {
  if (name == "union") return FineExtraction::kRowColUnion;
  if (name == "mutual") return FineExtraction::kMutual;
  throw Error("unknown fine extraction '" + name + "' (expected union or mutual)");
}

const char* fine_confidence_name(FineConfidence c) { return c == FineConfidence::kDual ? "dual" : "patch-max"; }

FineConfidence fine_confidence_parse(const std::string& name) {
  if (name == "patch-max") return FineConfidence::kPatchMax;
  if (name == "dual") return FineConfidence::kDual;
  throw Error("unknown fine confidence '" + name + "' (expected patch-max or dual)");
}

void CotregMatchOptions::validate() const {
  COTREG_CHECK(max_coarse >= 0, "CotregMatchOptions: max_coarse must be >= 0, got " << max_coarse);
  COTREG_CHECK(matcher == Matcher::kCoupledOt || matcher == Matcher::kMutualNn || matcher == Matcher::kCoupledOtPointwise ||
                   matcher == Matcher::kCoarseOtFineMnn || matcher == Matcher::kCoarseMnnFineOt,
               "CotregMatchOptions: unknown matcher");
}

namespace {
using MatD = ot::Mat<double>;
using VecD = ot::Vec<double>;

MatD to_mat(const Tensor& t, int64_t row0, int64_t rows) {
  ag::check_contiguous(t, "to_mat");
  const int64_t cols = t.shape[1];
  MatD m(rows, cols);
  for (int64_t r = 0; r < rows; ++r)
    for (int64_t k = 0; k < cols; ++k) m(r, k) = t.data()[(row0 + r) * cols + k];
  return m;
}

MatD gather_rows(const MatD& src, const std::vector<int32_t>& rows) {
  MatD m(static_cast<Eigen::Index>(rows.size()), src.cols());
  for (size_t k = 0; k < rows.size(); ++k) m.row(k) = src.row(rows[k]);
  return m;
}

MatD coords_of(const PointsF& p, const std::vector<int32_t>& rows) {
  MatD m(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t k = 0; k < rows.size(); ++k) m.row(k) = p.row(rows[k]).cast<double>();
  return m;
}

ot::CoupledOtOptions ot_options(const CotregConfig& c, const ot::CoupledOtOptions& base, bool pointwise_only = false) {
  ot::CoupledOtOptions o = base;
  if (!c.structural_matching || pointwise_only) o.xi2 = 0.0;
  return o;
}

VecD marginal(const CotregConfig& c, const std::vector<float>& prob, const std::vector<int32_t>& rows, int64_t offset) {
  VecD v(static_cast<Eigen::Index>(rows.size()));
  for (size_t k = 0; k < rows.size(); ++k) v[k] = c.overlap_marginals ? prob[rows[k] + offset] : 1.0;
  return v;
}

// -|f_i - g_j|^2 on the L2-normalised rows (N, M): the log of the kMutualNn similarity.
MatD neg_sq_feature_distance(const MatD& f, const MatD& g) { return -ot::cost_feature(f, g).array().square().matrix(); }

struct FineHit {
  int32_t s = 0, t = 0;
  float score = 0;
  int32_t patch = 0;  // index of the coarse match (patch pair) that found it
};
}  // namespace

CotregMatches cotreg_match(const CotregModel& model, const CotregForward& f, const CotregMatchOptions& opts) {
  opts.validate();
  const CotregConfig& c = model.config;
  CotregMatches out;
  const auto t0 = std::chrono::steady_clock::now();

  // Coarse: coupled OT on the superpoints (Eq. 17-18).
  const MatD Fp = to_mat(f.node_feats_src, 0, f.ns_src), Fq = to_mat(f.node_feats_tgt, 0, f.ns_tgt);
  std::vector<int32_t> all_p(f.ns_src), all_q(f.ns_tgt);
  std::iota(all_p.begin(), all_p.end(), 0);
  std::iota(all_q.begin(), all_q.end(), 0);
  const bool coarse_ot = opts.matcher != Matcher::kMutualNn && opts.matcher != Matcher::kCoarseMnnFineOt;
  const bool fine_ot = opts.matcher != Matcher::kMutualNn && opts.matcher != Matcher::kCoarseOtFineMnn;
  const bool pointwise_only = opts.matcher == Matcher::kCoupledOtPointwise;
  if (coarse_ot) {
    const std::vector<float> node_prob_p = sigmoid_of(f.node_logits_src), node_prob_q = sigmoid_of(f.node_logits_tgt);
    const ot::CoupledOtResult<double> coarse = ot::coupled_ot<double>(
        ot::cost_feature(Fp, Fq), ot::cost_structure(coords_of(f.src_nodes, all_p), Fp, c.lambda),
        ot::cost_structure(coords_of(f.tgt_nodes, all_q), Fq, c.lambda), marginal(c, node_prob_p, all_p, 0),
        marginal(c, node_prob_q, all_q, 0), ot_options(c, c.coarse_ot, pointwise_only));
    out.coarse_status = coarse.status;
    if (coarse.status != ot::CoupledStatus::Ok) return out;
    const double max_log = coarse.log_plan.maxCoeff();
    for (const auto& m : ot::extract_mutual(coarse.log_plan, ot::PlanScale::Log))
      out.coarse.push_back({m.i, m.j, std::exp(m.score - max_log)});
  } else {
    for (const auto& m : ot::extract_mutual(neg_sq_feature_distance(Fp, Fq), ot::PlanScale::Log))
      out.coarse.push_back({m.i, m.j, std::exp(m.score)});
  }
  std::stable_sort(out.coarse.begin(), out.coarse.end(),
                   [](const CoarseMatch& a, const CoarseMatch& b) { return a.score > b.score; });
  if (opts.max_coarse > 0 && static_cast<int>(out.coarse.size()) > opts.max_coarse) out.coarse.resize(opts.max_coarse);
  const auto t1 = std::chrono::steady_clock::now();

  // Fine: coupled OT per matched patch pair on the 32-d descriptors (Sec. 3.7).
  const Patches ps = patches_partition(f.src_points, f.src_nodes);
  const Patches pt = patches_partition(f.tgt_points, f.tgt_nodes);
  const std::vector<float> prob = sigmoid_of(f.point_logits);
  const MatD Fall = to_mat(f.point_feats, 0, f.n_src + f.n_tgt);
  std::vector<std::vector<FineHit>> hits(out.coarse.size());
  const ot::CoupledOtOptions fine_opts = ot_options(c, c.fine_ot, pointwise_only);
  // One patch pair per item, in parallel; an error names its pair (the first pair's is rethrown).
  const auto fine_pair = [&](long m) {
    const CoarseMatch& cm = out.coarse[m];
    const std::vector<int32_t> P = patch_truncate(ps.members[cm.i], prob.data(), c.patch_k);
    const std::vector<int32_t> Q = patch_truncate(pt.members[cm.j], prob.data() + f.n_src, c.patch_k);
    if (P.empty() || Q.empty()) return;
    std::vector<int32_t> Qall(Q.size());
    for (size_t k = 0; k < Q.size(); ++k) Qall[k] = static_cast<int32_t>(Q[k] + f.n_src);
    const MatD Fi = gather_rows(Fall, P), Fj = gather_rows(Fall, Qall);
    if (!fine_ot) {
      for (const auto& e : ot::extract_mutual(neg_sq_feature_distance(Fi, Fj), ot::PlanScale::Log))
        hits[m].push_back({P[e.i], Q[e.j], static_cast<float>(std::exp(e.score) * cm.score), static_cast<int32_t>(m)});
      return;
    }
    const ot::CoupledOtResult<double> r = ot::coupled_ot<double>(
        ot::cost_feature(Fi, Fj), ot::cost_structure(coords_of(f.src_points, P), Fi, c.lambda),
        ot::cost_structure(coords_of(f.tgt_points, Q), Fj, c.lambda), marginal(c, prob, P, 0),
        marginal(c, prob, Q, f.n_src), fine_opts);
    if (r.status != ot::CoupledStatus::Ok) return;
    const double mx = r.log_plan.maxCoeff();
    // kDual: log of the row and column sums of G (log-sum-exp, shifted by the max).
    Eigen::VectorXd lse_row, lse_col;
    if (opts.fine_confidence == FineConfidence::kDual) {
      const MatD G = (r.log_plan.array() - mx).exp().matrix();
      lse_row = G.rowwise().sum().array().log() + mx;
      lse_col = G.colwise().sum().transpose().array().log() + mx;
    }
    const auto add = [&](const std::vector<ot::Match<double>>& list) {
      for (const auto& e : list) {
        const double log_conf = opts.fine_confidence == FineConfidence::kDual
                                    ? 2 * e.score - lse_row[e.i] - lse_col[e.j]
                                    : e.score - mx;
        hits[m].push_back({P[e.i], Q[e.j], static_cast<float>(std::exp(log_conf) * cm.score), static_cast<int32_t>(m)});
      }
    };
    if (opts.fine_extraction == FineExtraction::kMutual) {
      add(ot::extract_mutual(r.log_plan, ot::PlanScale::Log));
    } else {
      add(ot::extract_row_argmax(r.log_plan, ot::PlanScale::Log));
      add(ot::extract_col_argmax(r.log_plan, ot::PlanScale::Log));
    }
  };
  parallel_for_dynamic(static_cast<long>(out.coarse.size()), true, [&](long m) {
    try {
      fine_pair(m);
    } catch (const Error& e) {
      throw Error("cotreg_match: fine level, patch pair " + std::to_string(m) + " (superpoints " +
                  std::to_string(out.coarse[m].i) + " and " + std::to_string(out.coarse[m].j) + "): " + e.what());
    }
  });
  // Merge, one entry per point pair. Patches partition the points and coarse matches are
  // mutual, so a point pair belongs to one patch pair only; it is found twice only as both its
  // row's and its column's argmax of that plan, with the same confidence.
  std::map<std::pair<int32_t, int32_t>, FineHit> best;
  for (const auto& list : hits)
    for (const FineHit& h : list) best.emplace(std::make_pair(h.s, h.t), h);
  std::vector<FineHit> merged;
  merged.reserve(best.size());
  for (const auto& [k, h] : best) merged.push_back(h);
  std::stable_sort(merged.begin(), merged.end(), [](const FineHit& a, const FineHit& b) { return a.score > b.score; });
  out.src.resize(static_cast<Eigen::Index>(merged.size()), 3);
  out.tgt.resize(static_cast<Eigen::Index>(merged.size()), 3);
  for (size_t k = 0; k < merged.size(); ++k) {
    out.src.row(k) = f.src_points.row(merged[k].s);
    out.tgt.row(k) = f.tgt_points.row(merged[k].t);
    out.score.push_back(merged[k].score);
    out.src_index.push_back(merged[k].s);
    out.tgt_index.push_back(merged[k].t);
    out.patch.push_back(merged[k].patch);
  }
  const auto t2 = std::chrono::steady_clock::now();
  out.coarse_seconds = std::chrono::duration<double>(t1 - t0).count();
  out.fine_seconds = std::chrono::duration<double>(t2 - t1).count();
  return out;
}

}  // namespace cotreg

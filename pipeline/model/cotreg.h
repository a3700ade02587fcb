// The COTReg network (paper Sec. 3.6-3.7): shared KPConv encoder -> superpoints, positional
// encoding + overlap attention + overlap scores, coarse coupled OT + mutual NN (Eq. 18),
// decoder -> 32-d descriptors and per-point overlap scores, patches truncated to K by overlap,
// fine coupled OT per matched patch pair -> point correspondences with confidence.
// Losses (Sec. 3.8): coarse overlap-weighted circle loss, coarse BCE, fine circle loss, fine BCE.
// Every ambiguity of the paper and what we chose: docs/decisions.md ("Model").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "autograd/tape.h"
#include "autograd/tensor.h"
#include "kpconv/backbone.h"
#include "kpconv/pyramid.h"
#include "nn/params.h"
#include "ot/coupled.h"
#include "pipeline/geometry/point_cloud.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/model/losses.h"
#include "pipeline/model/overlap_attention.h"

namespace cotreg {

struct CotregConfig {
  std::string name = "3dmatch";
  BackboneConfig backbone = BackboneConfig::cofinet_3dmatch();  // out_feats / decoder_in are derived
  int64_t descriptor_dim = 32;  // per-point descriptor (paper: 32)
  int64_t heads = 4;            // attention heads (paper: 4)
  std::vector<AttentionKind> attention = {AttentionKind::kSelf, AttentionKind::kCross, AttentionKind::kSelf};
  int pe_k = 5;                 // Eq. 15 neighbours (paper: 5)

  // Ablation switches (paper Table 5), each a flag, not a code fork.
  bool positional_encoding = true;   // PE
  bool overlap_marginals = true;     // OS: false = uniform marginals (all ones) in both OT layers
  bool structural_matching = true;   // SM: false = xi2 = 0 (pointwise matching only, PM)

  ot::CoupledOtOptions coarse_ot;  // paper defaults (eps 1e-3, tau 5, N_I 100, N_O 20)
  ot::CoupledOtOptions fine_ot;
  double lambda = 0.1;             // Eq. 10-11
  int patch_k = 64;                // K: 64 (3DMatch), 32 (KITTI)
  // Inference only: the test-time rotation search the CLI (register, eval, demo) runs when
  // --rotation-search is not given, by name ("none", "t12", "o24", "i60", "plane";
  // pipeline/model/rotation_search.h). Stored by `cotreg retune --rotation-search`; library
  // callers set LearnedRegisterOptions::rotation_search themselves (the experiments: none).
  std::string rotation_search = "none";

  // Supervision radii (metres; 3DMatch values of the paper) and sampling.
  double overlap_radius = 0.0375;  // r_o
  double pos_radius = 0.0375;      // r_p
  double neg_radius = 0.10;        // r_n
  double coarse_pos_overlap = 0.1; // a superpoint pair is positive at >= 10 % patch overlap
  int train_coarse_samples = 128;  // coarse correspondences sampled for the fine losses
  CircleLossOptions coarse_circle;
  CircleLossOptions fine_circle;

  uint64_t seed = 0;

  void validate() const;  // throws cotreg::Error naming the field
  static CotregConfig threedmatch();  // the paper's widths at 2.5 cm
  static CotregConfig cpu_small();    // half widths at 5 cm, K = 32: trains on this machine
};

struct CotregModel {
  CotregConfig config;
  Backbone backbone;
  PositionalEncodingT<float> pe;
  OverlapAttentionT<float> attention;
};

// A new model (random weights, kernel points drawn). KernelInit::kForRestore skips the kernel
// disposition for a model that a checkpoint fills next (cotreg_model_load; backbone.h).
CotregModel cotreg_model_make(const CotregConfig& config, KernelInit init = KernelInit::kDraw);
// Trainable parameters (stable names for checkpoints and optimisers).
nn::NamedParams cotreg_model_parameters(const CotregModel& model);
// Fixed buffers saved with the model (KPConv kernel points: loaded, never regenerated).
nn::NamedParams cotreg_model_buffers(const CotregModel& model);

// One forward pass on a pair (both clouds already at the first voxel size).
struct CotregForward {
  Pyramid pyramid;
  int64_t n_src = 0, n_tgt = 0;        // stage-0 points
  int64_t ns_src = 0, ns_tgt = 0;      // superpoints
  PointsF src_points, tgt_points;      // stage 0
  PointsF src_nodes, tgt_nodes;        // superpoints
  ag::Tensor node_feats_src, node_feats_tgt;    // (ns, b) after attention
  ag::Tensor node_logits_src, node_logits_tgt;  // (ns, 1) overlap logits
  ag::Tensor point_feats;   // (n_src + n_tgt, 32) L2-normalised descriptors, source rows first
  ag::Tensor point_logits;  // (n_src + n_tgt, 1) per-point overlap logits
};
// Throws cotreg::Error naming `what` on empty / non-finite clouds.
// tgt_part: when not null, the target's pyramid part, kpconv_pyramid_cloud(tgt, the model's
// pyramid options), reused instead of rebuilt (a rotation search turns only the source); the
// forward is then bit for bit the one without it. Throws if it was built from another cloud.
// memory_budget (bytes; 0: memory_available_bytes(), common/memory.h): once the pyramid is built, a pair whose
// coarse level would need more (cotreg_coarse_bytes) is refused with an error naming the
// superpoint counts, before any O(Ns Ms) work, rather than running the machine out of memory
// (a LiDAR scan in metres under a 5 cm indoor model: ~19 000 superpoints a side, ~44 GiB).
CotregForward cotreg_forward(ag::Tape& tape, const CotregModel& model, const PointsF& src, const PointsF& tgt,
                             const std::string& what = "pair", const PyramidCloud* tgt_part = nullptr,
                             double memory_budget = 0);

// About the bytes the coarse level holds at its peak on ns_src x ns_tgt superpoints: the coupled
// OT's inputs Cpq, Cp, Cq and its largest workspace (ot::coupled_ot_workspace_bytes; doubles),
// which outweigh the attention maps: 8 (10 N M + 3 (N^2 + M^2)). Within ~10 % of the measured
// peak RSS (docs/benchmarks.md, "The coarse level's memory").
double cotreg_coarse_bytes(int64_t ns_src, int64_t ns_tgt);

struct CotregLossParts {
  double coarse_circle = 0, coarse_bce = 0, fine_circle = 0, fine_bce = 0, total = 0;
  int coarse_positive_pairs = 0;  // superpoint pairs with overlap >= coarse_pos_overlap
  int coarse_sampled_pairs = 0;   // of those, the ones the fine loss samples (<= train_coarse_samples)
  int fine_pairs = 0;             // sampled patch pairs that contributed to the fine loss
  std::vector<double> fine_circle_each;  // (fine_pairs) each one's fine circle loss; fine_circle is their mean
};
// The ground truth cotreg_loss accepts: rigid to this (transform_rigid_deviation), since its
// labels map points by T. The loaders accept up to kGtRigidTolerance (1e-2, the files' rounding);
// train_items projects such a ground truth onto the nearest rigid transform, so whatever a loader
// accepts trains (docs/decisions.md, "Ground truth rounded beyond the loss's tolerance").
constexpr double kLossRigidTolerance = 1e-4;
// L = L_C + L_CO + L_F + L_FO against the ground truth T (p_tgt = T p_src), rigid to
// kLossRigidTolerance. `seed` drives the sampling of the coarse correspondences. Returns a scalar
// on the tape.
ag::Tensor cotreg_loss(ag::Tape& tape, const CotregModel& model, const CotregForward& fwd, const Transform& T_gt,
                       uint64_t seed, CotregLossParts* parts = nullptr);

// ---------------------------------------------------------------- inference
// How correspondences are drawn from the learned features (docs/decisions.md, "Evaluation tables").
//  kCoupledOt: the paper's matcher. Coarse: coupled OT on the superpoints (Eq. 17) with the overlap
//    scores as marginals, then mutual NN on the plan (Eq. 18), score Gamma_ij / max Gamma. Fine:
//    coupled OT per matched patch pair, row argmax U column argmax, score Gamma_kl / max Gamma
//    times the coarse score.
//  kMutualNn: the same features, patches and truncation, no OT at all: mutual nearest neighbours
//    in descriptor space at both levels, score exp(-|f_i - g_j|^2) on the L2-normalised
//    features (GeoTransformer's superpoint similarity), fine score times the coarse score.
//    The baseline of the paper's PM vs PM+SM comparison.
//  kCoupledOtPointwise: kCoupledOt with xi2 = 0 in both OT layers (pointwise matching only, the
//    paper's PM row of Table 5) on a model trained with SM: the SM switch at inference time.
//  kCoarseOtFineMnn, kCoarseMnnFineOt: one level from kCoupledOt and the other from kMutualNn,
//    to tell which level the OT helps or hurts (the 2 x 2 design with cot and mnn).
enum class Matcher { kCoupledOt, kMutualNn, kCoupledOtPointwise, kCoarseOtFineMnn, kCoarseMnnFineOt };
const char* matcher_name(Matcher m);  // "cot", "mnn", "cot-pm", "cot-mnn", "mnn-cot"
Matcher matcher_parse(const std::string& name);  // throws cotreg::Error on anything else

// How a fine OT plan (one matched patch pair) becomes correspondences.
//  kRowColUnion: row argmax U column argmax (CoFiNet's mutual=False; the default).
//  kMutual: entries that are both their row's and their column's argmax (mutual NN on the plan).
enum class FineExtraction { kRowColUnion, kMutual };
const char* fine_extraction_name(FineExtraction e);            // "union", "mutual"
FineExtraction fine_extraction_parse(const std::string& name);  // throws cotreg::Error on anything else

// The confidence of a fine correspondence (k, l) of one patch pair's plan G, times the coarse
// score:
//  kPatchMax: G_kl / max G (the default): every patch pair's best entry scores 1.
//  kDual: (G_kl / sum_l' G_kl') (G_kl / sum_k' G_k'l), the dual normalisation GeoTransformer
//    applies to superpoint scores: high only where both the row and the column are peaked, so
//    it ranks across patch pairs.
enum class FineConfidence { kPatchMax, kDual };
const char* fine_confidence_name(FineConfidence c);             // "patch-max", "dual"
FineConfidence fine_confidence_parse(const std::string& name);  // throws cotreg::Error on anything else

struct CotregMatchOptions {
  int max_coarse = 0;  // keep at most this many coarse matches (best first), 0 = all mutual NN
  Matcher matcher = Matcher::kCoupledOt;
  FineExtraction fine_extraction = FineExtraction::kRowColUnion;  // matchers with a fine OT level
  FineConfidence fine_confidence = FineConfidence::kPatchMax;     // matchers with a fine OT level
  void validate() const;
};
struct CoarseMatch {
  int i = 0, j = 0;    // superpoint indices (source, target)
  double score = 0;    // Gamma_ij / max Gamma
};
struct CotregMatches {
  std::vector<CoarseMatch> coarse;
  PointsF src, tgt;            // (K, 3) corresponding points, best first
  std::vector<float> score;    // (K) confidence in (0, 1]
  std::vector<int32_t> src_index, tgt_index;  // stage-0 point indices
  std::vector<int32_t> patch;  // (K) index into `coarse` of the patch pair that found it (its best-confidence one)
  ot::CoupledStatus coarse_status = ot::CoupledStatus::Ok;  // always Ok for kMutualNn
  double coarse_seconds = 0, fine_seconds = 0;
};
// No gradient; uses only the network outputs (no ground truth).
CotregMatches cotreg_match(const CotregModel& model, const CotregForward& fwd, const CotregMatchOptions& opts = {});

}  // namespace cotreg

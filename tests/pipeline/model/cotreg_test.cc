#include "pipeline/model/cotreg.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include <cmath>
#include <string>

#include "autograd/ops.h"
#include "common/check.h"
#include "nn/optim.h"
#include "pipeline/io/cloud_io.h"
#include "ot/costs.h"
#include "ot/coupled.h"
#include "ot/extract.h"
#include "pipeline/model/patches.h"
#include "pipeline/train/crop_pairs.h"
#include "tests/error_message.h"
#include "tests/omp_threads.h"
#include "tests/pipeline/model/tiny_config.h"

namespace cotreg {
namespace {

using MatD = ot::Mat<double>;
using VecD = ot::Vec<double>;

CotregConfig tiny_config() { return test::tiny_cotreg_config(); }

// (source, target) point index -> confidence of a match list.
std::map<std::pair<int32_t, int32_t>, float> score_by_pair(const CotregMatches& m) {
  std::map<std::pair<int32_t, int32_t>, float> s;
  for (size_t k = 0; k < m.score.size(); ++k) s[{m.src_index[k], m.tgt_index[k]}] = m.score[k];
  return s;
}

const CropPair& real_pair() {
  static const CropPair pair = [] {
    const std::string path = std::string(COTREG_DATA_DIR) + "/single_scans_unposed/scannet_scene0000_00_recon.ply";
    CropPairOptions o;
    o.voxel = 0.15;
    o.overlap_min = 0.5;
    o.overlap_max = 0.6;
    return crop_pair_make(cloud_read(path), o, 3, path);
  }();
  return pair;
}

TEST(Cotreg, ForwardShapesAndLossParts) {
  const CotregModel model = cotreg_model_make(tiny_config());
  ag::Tape tape;
  const CropPair& p = real_pair();
  const CotregForward f = cotreg_forward(tape, model, p.source.points, p.target.points);
  EXPECT_EQ(f.n_src, p.source.size());
  EXPECT_EQ(f.n_tgt, p.target.size());
  ASSERT_EQ(f.point_feats.shape, (ag::Shape{f.n_src + f.n_tgt, 32}));
  ASSERT_EQ(f.point_logits.shape, (ag::Shape{f.n_src + f.n_tgt, 1}));
  ASSERT_EQ(f.node_feats_src.shape, (ag::Shape{f.ns_src, 32}));
  ASSERT_EQ(f.node_logits_tgt.shape, (ag::Shape{f.ns_tgt, 1}));
  for (int64_t r = 0; r < f.n_src + f.n_tgt; r += 97) {
    double n2 = 0;
    for (int k = 0; k < 32; ++k) n2 += std::pow(f.point_feats.data()[r * 32 + k], 2);
    EXPECT_NEAR(n2, 1.0, 1e-4);
  }
  CotregLossParts parts;
  const ag::Tensor loss = cotreg_loss(tape, model, f, p.T_gt, 0, &parts);
  EXPECT_TRUE(std::isfinite(parts.total));
  // The fine loss samples train_coarse_samples of the positives (more here) and averages the
  // patch pairs' circle losses.
  EXPECT_GT(parts.coarse_positive_pairs, model.config.train_coarse_samples);
  EXPECT_EQ(parts.coarse_sampled_pairs, model.config.train_coarse_samples);
  EXPECT_GT(parts.fine_pairs, 1);
  EXPECT_LE(parts.fine_pairs, parts.coarse_sampled_pairs);
  ASSERT_EQ(parts.fine_circle_each.size(), static_cast<size_t>(parts.fine_pairs));
  double mean = 0;
  for (double v : parts.fine_circle_each) mean += v / parts.fine_pairs;
  EXPECT_NEAR(parts.fine_circle, mean, 1e-6 * std::max(1.0, mean));
  // only patch pairs with a usable row or column count (a circle loss that has one is > 0)
  for (double v : parts.fine_circle_each) EXPECT_GT(v, 0.0);
  EXPECT_GT(parts.coarse_circle, 0);
  EXPECT_NEAR(parts.total, parts.coarse_circle + parts.coarse_bce + parts.fine_circle + parts.fine_bce, 1e-4);
  EXPECT_NEAR(loss.data()[0], parts.total, 1e-6);
}

// The target's pyramid part given to the forward (as the rotation search does) changes nothing:
// descriptors and overlap logits bit for bit; a part of another cloud is refused.
TEST(Cotreg, ForwardWithTheTargetsPyramidPartIsTheSame) {
  const CotregModel model = cotreg_model_make(tiny_config());
  const CropPair& p = real_pair();
  ag::Tape t1, t2;
  const CotregForward a = cotreg_forward(t1, model, p.source.points, p.target.points);
  const PyramidCloud part = kpconv_pyramid_cloud(p.target.points, model.config.backbone.pyramid);
  const CotregForward b = cotreg_forward(t2, model, p.source.points, p.target.points, "pair", &part);
  EXPECT_EQ(a.point_feats.to_vector(), b.point_feats.to_vector());
  EXPECT_EQ(a.point_logits.to_vector(), b.point_logits.to_vector());
  EXPECT_EQ(a.node_logits_src.to_vector(), b.node_logits_src.to_vector());
  const PyramidCloud other = kpconv_pyramid_cloud(p.source.points, model.config.backbone.pyramid);
  ag::Tape t3;
  EXPECT_THROW(cotreg_forward(t3, model, p.source.points, p.target.points, "pair", &other), Error);
}

// A few Adam steps on one pair must lower its loss, and every gradient must be finite.
TEST(Cotreg, AdamStepsOnOnePairLowerTheLoss) {
  const CotregModel model = cotreg_model_make(tiny_config());
  nn::NamedParams params = cotreg_model_parameters(model);
  nn::AdamOptions ao;
  ao.lr = 2e-3;
  nn::Optimizer opt = nn::adam_create(params, ao);
  const CropPair& p = real_pair();
  std::vector<double> losses;
  for (int step = 0; step < 6; ++step) {
    ag::Tape tape;
    const CotregForward f = cotreg_forward(tape, model, p.source.points, p.target.points);
    CotregLossParts parts;
    ag::Tensor loss = cotreg_loss(tape, model, f, p.T_gt, 0, &parts);
    ag::backward(tape, loss);
    if (step == 0) {
      int64_t with_grad = 0;
      for (size_t k = 0; k < params.size(); ++k) {
        const ag::Tensor& t = params.tensors[k];
        bool any = false;
        for (int64_t e = 0; e < t.numel(); ++e) {
          ASSERT_TRUE(std::isfinite(t.grad_data()[e])) << params.names[k];
          any |= t.grad_data()[e] != 0.0f;
        }
        with_grad += any;
      }
      // Every parameter is on a loss path (the PE's and attention's included).
      EXPECT_GE(with_grad, static_cast<int64_t>(params.size()) - 2) << with_grad << " of " << params.size();
    }
    nn::optimizer_step(opt);
    nn::optimizer_zero_grad(opt);
    losses.push_back(parts.total);
  }
  EXPECT_LT(losses.back(), 0.9 * losses.front()) << losses.front() << " -> " << losses.back();
}

// The tiny model's forward pass on the real pair without gradients: what the matching tests share.
struct TinyInference {
  CotregModel model = cotreg_model_make(tiny_config());
  ag::Tape tape;
  CotregForward f;
  TinyInference() {
    ag::NoGradGuard ng(tape);
    f = cotreg_forward(tape, model, real_pair().source.points, real_pair().target.points);
  }
};

// TinyInference's default matches with both clouds' patches.
struct TinyMatches : TinyInference {
  CotregMatches m = cotreg_match(model, f);
  Patches ps = patches_partition(f.src_points, f.src_nodes);
  Patches pt = patches_partition(f.tgt_points, f.tgt_nodes);
};

TEST(Cotreg, MatchingIsDeterministicAndConfident) {
  const TinyInference ti;
  const CotregModel& model = ti.model;
  const CotregForward& f = ti.f;
  const CotregMatches a = cotreg_match(model, f);
  const CotregMatches b = cotreg_match(model, f);
  ASSERT_EQ(a.coarse_status, ot::CoupledStatus::Ok);
  EXPECT_FALSE(a.coarse.empty());
  ASSERT_GT(a.score.size(), 0u);
  EXPECT_EQ(a.src_index, b.src_index);
  EXPECT_EQ(a.tgt_index, b.tgt_index);
  EXPECT_EQ(a.score, b.score);
  for (size_t k = 0; k < a.score.size(); ++k) {
    EXPECT_GT(a.score[k], 0.0f);
    EXPECT_LE(a.score[k], 1.0f);
    if (k > 0) {
      EXPECT_LE(a.score[k], a.score[k - 1]);
    }
  }
}

// An error inside the fine level's parallel loop over patch pairs leaves it as a cotreg::Error
// naming the first failing pair, for 1 thread and 2 (an exception escaping an OpenMP region ends
// the process): here every source descriptor is zeroed, which the fine OT cannot normalise.
TEST(Cotreg, AFineLevelErrorNamesTheFirstFailingPatchPairForAnyThreadCount) {
  TinyInference ti;
  const CotregMatches ok = cotreg_match(ti.model, ti.f);
  ASSERT_GT(ok.coarse.size(), 1u);
  float* feats = ti.f.point_feats.data();
  std::fill(feats, feats + ti.f.n_src * ti.f.point_feats.shape[1], 0.0f);
  for (const int threads : {1, 2}) {
    const test::OmpThreads t(threads);
    const std::string msg = test::error_message([&] { cotreg_match(ti.model, ti.f); });
    const std::string pair0 = "cotreg_match: fine level, patch pair 0 (superpoints " + std::to_string(ok.coarse[0].i) +
                              " and " + std::to_string(ok.coarse[0].j) + "): cost_normalise_rows: feature row 0 is zero";
    EXPECT_EQ(msg.rfind(pair0, 0), 0u) << threads << ": " << msg;
  }
}

// The memory guard: a budget one byte below the coarse level's estimate refuses the pair after
// the pyramid, naming the superpoint counts and the model's spacing; the estimate itself passes.
TEST(Cotreg, AForwardBeyondItsMemoryBudgetIsRefusedNamingTheSuperpoints) {
  TinyInference ti;  // its forward had the default budget
  const CotregForward& f = ti.f;
  const CropPair& p = real_pair();
  ag::NoGradGuard ng(ti.tape);
  const double need = cotreg_coarse_bytes(f.ns_src, f.ns_tgt);
  const std::string msg = test::error_message(
      [&] { cotreg_forward(ti.tape, ti.model, p.source.points, p.target.points, "crop", nullptr, need - 1); });
  const std::string head = "crop: " + std::to_string(f.ns_src) + " and " + std::to_string(f.ns_tgt) +
                           " superpoints: the coarse level would need about ";
  EXPECT_EQ(msg.rfind(head, 0), 0u) << msg;
  EXPECT_NE(
      msg.find(
          "superpoints are 0.6 m apart (first voxel 0.150 m; `cotreg register --data-voxel V`"),
      std::string::npos)
      << msg;
  const CotregForward g = cotreg_forward(ti.tape, ti.model, p.source.points, p.target.points, "crop", nullptr, need);
  EXPECT_EQ(g.ns_src, f.ns_src);
}

// cotreg_coarse_bytes against what the coupled solver holds on such a problem: its inputs Cpq, Cp,
// Cq and the workspace it reports. The estimate must cover them (a matrix added to the solver
// without updating the estimate fails here) and not exceed them by more than the attention maps
// and cost builders' temporaries (~15-20 %; the peak RSS is within ~10 % of the estimate).
TEST(Cotreg, CoarseBytesCoverTheCoupledSolversMatrices) {
  EXPECT_EQ(cotreg_coarse_bytes(100, 200), 8.0 * (10 * 100 * 200 + 3 * (100 * 100 + 200 * 200)));
  for (const int n : {60, 200}) {
    const int m = n * 4 / 3;
    const MatD f = MatD::Random(n, 32), g = MatD::Random(m, 32), pn = MatD::Random(n, 3), qn = MatD::Random(m, 3);
    const ot::CoupledOtResult<double> r = ot::coupled_ot<double>(
        ot::cost_feature(ot::cost_normalise_rows(f), ot::cost_normalise_rows(g)), ot::cost_structure(pn, f, 0.1),
        ot::cost_structure(qn, g, 0.1), VecD::Constant(n, 0.5), VecD::Constant(m, 0.5), ot::CoupledOtOptions{});
    const double held = double(r.workspace_bytes) + 8.0 * (double(n) * m + double(n) * n + double(m) * m);
    EXPECT_GE(cotreg_coarse_bytes(n, m), held) << n;
    EXPECT_LE(cotreg_coarse_bytes(n, m), 1.3 * held) << n;
  }
}

// CotregMatches::patch (the LGR groups): each correspondence names a coarse match whose two
// patches hold its source and target points, and whose confidence bounds its own.
TEST(Cotreg, EachCorrespondenceNamesThePatchPairThatFoundIt) {
  const TinyMatches tm;
  const CotregMatches& m = tm.m;
  const Patches &ps = tm.ps, &pt = tm.pt;
  ASSERT_GT(m.score.size(), 0u);
  ASSERT_EQ(m.patch.size(), m.score.size());
  std::set<int32_t> used;
  for (size_t k = 0; k < m.score.size(); ++k) {
    ASSERT_GE(m.patch[k], 0);
    ASSERT_LT(m.patch[k], static_cast<int32_t>(m.coarse.size()));
    const CoarseMatch& c = m.coarse[m.patch[k]];
    EXPECT_EQ(ps.point_to_node[m.src_index[k]], c.i) << k;
    EXPECT_EQ(pt.point_to_node[m.tgt_index[k]], c.j) << k;
    EXPECT_LE(m.score[k], c.score * (1 + 1e-6)) << k;
    used.insert(m.patch[k]);
  }
  EXPECT_GT(used.size(), 1u);
}

// kMutualNn: coarse matches are exactly the mutual nearest neighbours of the L2-normalised
// superpoint features, scored exp(-d^2); fine matches are ordered, scored in (0, 1].
TEST(Cotreg, MutualNnMatcherPairsMutualNearestFeatures) {
  const TinyInference ti;
  const CotregModel& model = ti.model;
  const CotregForward& f = ti.f;
  CotregMatchOptions mo;
  mo.matcher = Matcher::kMutualNn;
  const CotregMatches m = cotreg_match(model, f, mo);
  auto rows = [](const ag::Tensor& t) {
    Eigen::MatrixXd x(t.shape[0], t.shape[1]);
    for (int64_t r = 0; r < t.shape[0]; ++r)
      for (int64_t c = 0; c < t.shape[1]; ++c) x(r, c) = t.data()[r * t.shape[1] + c];
    return Eigen::MatrixXd(x.rowwise().normalized());
  };
  const Eigen::MatrixXd F = rows(f.node_feats_src), G = rows(f.node_feats_tgt);
  Eigen::MatrixXd D2(F.rows(), G.rows());
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (Eigen::Index j = 0; j < G.rows(); ++j) D2(i, j) = (F.row(i) - G.row(j)).squaredNorm();
  int mutual = 0;
  for (Eigen::Index i = 0; i < F.rows(); ++i) {
    Eigen::Index j, i2;
    D2.row(i).minCoeff(&j);
    D2.col(j).minCoeff(&i2);
    mutual += i2 == i;
  }
  ASSERT_GT(mutual, 0);
  ASSERT_EQ(static_cast<int>(m.coarse.size()), mutual);
  for (const CoarseMatch& c : m.coarse) {
    Eigen::Index j, i2;
    D2.row(c.i).minCoeff(&j);
    D2.col(c.j).minCoeff(&i2);
    EXPECT_EQ(j, c.j);
    EXPECT_EQ(i2, c.i);
    EXPECT_NEAR(c.score, std::exp(-D2(c.i, c.j)), 1e-6);
  }
  ASSERT_GT(m.score.size(), 0u);
  for (size_t k = 0; k < m.score.size(); ++k) {
    EXPECT_GT(m.score[k], 0.0f);
    EXPECT_LE(m.score[k], 1.0f);
    if (k > 0) {
      EXPECT_LE(m.score[k], m.score[k - 1]);
    }
  }
  const CotregMatches cot = cotreg_match(model, f);
  EXPECT_NE(cot.src_index, m.src_index);
  EXPECT_EQ(matcher_parse("mnn"), Matcher::kMutualNn);
  EXPECT_STREQ(matcher_name(Matcher::kCoupledOt), "cot");
  EXPECT_THROW(matcher_parse("sinkhorn"), Error);
}

// cot-pm is the SM switch at inference time: the same matches as a model configured with
// structural_matching = false.
TEST(Cotreg, PointwiseMatcherEqualsTheStructuralMatchingSwitch) {
  CotregConfig c = tiny_config();
  const CotregModel with_sm = cotreg_model_make(c);
  c.structural_matching = false;
  CotregModel without_sm = with_sm;
  without_sm.config = c;
  const CropPair& p = real_pair();
  ag::Tape tape;
  ag::NoGradGuard ng(tape);
  const CotregForward f = cotreg_forward(tape, with_sm, p.source.points, p.target.points);
  CotregMatchOptions pm;
  pm.matcher = Matcher::kCoupledOtPointwise;
  const CotregMatches a = cotreg_match(with_sm, f, pm);
  const CotregMatches b = cotreg_match(without_sm, f);
  const CotregMatches full = cotreg_match(with_sm, f);
  ASSERT_GT(a.score.size(), 0u);
  EXPECT_EQ(a.src_index, b.src_index);
  EXPECT_EQ(a.tgt_index, b.tgt_index);
  EXPECT_EQ(a.score, b.score);
  EXPECT_NE(a.score, full.score);
  EXPECT_EQ(matcher_parse("cot-pm"), Matcher::kCoupledOtPointwise);
}

// The hybrids take each level from its parent: cot-mnn has cot's coarse matches, mnn-cot has
// mnn's, and each one's fine correspondences differ from both parents'.
TEST(Cotreg, HybridMatchersTakeEachLevelFromItsParent) {
  const TinyInference ti;
  const CotregModel& model = ti.model;
  const CotregForward& f = ti.f;
  auto run = [&](Matcher m) {
    CotregMatchOptions o;
    o.matcher = m;
    return cotreg_match(model, f, o);
  };
  const CotregMatches cot = run(Matcher::kCoupledOt), mnn = run(Matcher::kMutualNn);
  const CotregMatches cot_mnn = run(Matcher::kCoarseOtFineMnn), mnn_cot = run(Matcher::kCoarseMnnFineOt);
  auto same_coarse = [](const CotregMatches& a, const CotregMatches& b) {
    if (a.coarse.size() != b.coarse.size()) return false;
    for (size_t k = 0; k < a.coarse.size(); ++k)
      if (a.coarse[k].i != b.coarse[k].i || a.coarse[k].j != b.coarse[k].j || a.coarse[k].score != b.coarse[k].score)
        return false;
    return true;
  };
  ASSERT_GT(cot.coarse.size(), 0u);
  ASSERT_GT(mnn.coarse.size(), 0u);
  EXPECT_TRUE(same_coarse(cot_mnn, cot));
  EXPECT_TRUE(same_coarse(mnn_cot, mnn));
  EXPECT_FALSE(same_coarse(cot, mnn));
  ASSERT_GT(cot_mnn.score.size(), 0u);
  ASSERT_GT(mnn_cot.score.size(), 0u);
  EXPECT_NE(cot_mnn.src_index, cot.src_index);
  EXPECT_NE(mnn_cot.src_index, mnn.src_index);
  // Mutual NN keeps at most one match per point on each side of a patch pair: fewer than
  // OT's row U column argmax on the same coarse matches.
  EXPECT_LT(cot_mnn.score.size(), cot.score.size());
  EXPECT_EQ(matcher_parse("cot-mnn"), Matcher::kCoarseOtFineMnn);
  EXPECT_STREQ(matcher_name(Matcher::kCoarseMnnFineOt), "mnn-cot");
}

// The default fine extraction is the union of each patch plan's row and column argmaxes (Sec.
// 3.7), so every point of both truncated patches of a matched patch pair is in at least one of
// its correspondences: rows cover the source patch, columns the target patch. (Patches partition
// the points and coarse matches are mutual, so a point pair belongs to one patch pair only.)
TEST(Cotreg, UnionFineExtractionCoversBothTruncatedPatches) {
  const TinyMatches tm;
  const CotregForward& f = tm.f;
  const CotregMatches& m = tm.m;
  const Patches &ps = tm.ps, &pt = tm.pt;
  ASSERT_GT(m.score.size(), 0u);
  std::vector<float> prob(static_cast<size_t>(f.n_src + f.n_tgt));
  for (size_t k = 0; k < prob.size(); ++k) prob[k] = 1.0f / (1.0f + std::exp(-f.point_logits.data()[k]));
  std::map<int32_t, std::set<int32_t>> src_of, tgt_of;  // coarse match -> its correspondences' points
  for (size_t k = 0; k < m.score.size(); ++k) {
    src_of[m.patch[k]].insert(m.src_index[k]);
    tgt_of[m.patch[k]].insert(m.tgt_index[k]);
  }
  int checked = 0, wider = 0;
  for (const auto& [c, srcs] : src_of) {
    const CoarseMatch& cm = m.coarse[c];
    const std::vector<int32_t> P = patch_truncate(ps.members[cm.i], prob.data(), tm.model.config.patch_k);
    const std::vector<int32_t> Q = patch_truncate(pt.members[cm.j], prob.data() + f.n_src, tm.model.config.patch_k);
    EXPECT_EQ(srcs, std::set<int32_t>(P.begin(), P.end())) << "coarse match " << c;
    EXPECT_EQ(tgt_of[c], std::set<int32_t>(Q.begin(), Q.end())) << "coarse match " << c;
    ++checked;
    wider += P.size() != Q.size();
  }
  EXPECT_GT(checked, 1);
  EXPECT_GT(wider, 0) << "every patch pair had equal sizes: rows alone could cover both";
}

// Mutual extraction keeps exactly the union's entries that are both their row's and their
// column's argmax: a subset of the default, with the same scores.
TEST(Cotreg, MutualFineExtractionIsTheMutualSubsetOfTheUnion) {
  const TinyInference ti;
  const CotregModel& model = ti.model;
  const CotregForward& f = ti.f;
  CotregMatchOptions o;
  const CotregMatches all = cotreg_match(model, f, o);
  o.fine_extraction = FineExtraction::kMutual;
  const CotregMatches mutual = cotreg_match(model, f, o);
  ASSERT_GT(mutual.score.size(), 0u);
  EXPECT_LT(mutual.score.size(), all.score.size());
  const auto in_all = score_by_pair(all);
  for (size_t k = 0; k < mutual.score.size(); ++k) {
    const auto it = in_all.find({mutual.src_index[k], mutual.tgt_index[k]});
    ASSERT_NE(it, in_all.end()) << k;
    EXPECT_EQ(it->second, mutual.score[k]);
  }
  EXPECT_EQ(fine_extraction_parse("mutual"), FineExtraction::kMutual);
  EXPECT_STREQ(fine_extraction_name(FineExtraction::kRowColUnion), "union");
  EXPECT_THROW(fine_extraction_parse("topk"), Error);
}

// The dual confidence keeps the same correspondences and reorders them: each is
// G_kl^2 / (row sum x column sum) of its patch plan times the coarse score, so it is in (0, 1]
// and at most the coarse score (both ratios are <= 1).
TEST(Cotreg, DualFineConfidenceReranksTheSameCorrespondences) {
  const TinyInference ti;
  const CotregModel& model = ti.model;
  const CotregForward& f = ti.f;
  CotregMatchOptions o;
  const CotregMatches base = cotreg_match(model, f, o);
  o.fine_confidence = FineConfidence::kDual;
  const CotregMatches dual = cotreg_match(model, f, o);
  ASSERT_EQ(dual.score.size(), base.score.size());
  const auto base_score = score_by_pair(base);
  const float best_coarse = static_cast<float>(base.coarse.front().score);
  for (size_t k = 0; k < dual.score.size(); ++k) {
    ASSERT_NE(base_score.find({dual.src_index[k], dual.tgt_index[k]}), base_score.end());
    EXPECT_GT(dual.score[k], 0.0f);
    EXPECT_LE(dual.score[k], best_coarse * (1 + 1e-6f));
    if (k > 0) {
      EXPECT_LE(dual.score[k], dual.score[k - 1]);
    }
  }
  EXPECT_NE(dual.src_index, base.src_index);  // a different order
  EXPECT_EQ(fine_confidence_parse("dual"), FineConfidence::kDual);
  EXPECT_STREQ(fine_confidence_name(FineConfidence::kPatchMax), "patch-max");
  EXPECT_THROW(fine_confidence_parse("max"), Error);
}

// max_coarse keeps the K most confident coarse matches of the full list, and the fine level
// only draws from their patch pairs.
TEST(Cotreg, MaxCoarseKeepsTheMostConfidentCoarseMatches) {
  const TinyInference ti;
  const CotregModel& model = ti.model;
  const CotregForward& f = ti.f;
  CotregMatchOptions o;
  const CotregMatches all = cotreg_match(model, f, o);
  ASSERT_GT(all.coarse.size(), 4u);
  o.max_coarse = 3;
  const CotregMatches top = cotreg_match(model, f, o);
  ASSERT_EQ(top.coarse.size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(top.coarse[k].i, all.coarse[k].i);
    EXPECT_EQ(top.coarse[k].j, all.coarse[k].j);
  }
  EXPECT_LT(top.score.size(), all.score.size());
  EXPECT_GT(top.score.size(), 0u);
  o.max_coarse = -1;
  EXPECT_THROW(cotreg_match(model, f, o), Error);
}

TEST(Cotreg, AblationSwitchesChangeTheCoarsePlan) {
  CotregConfig c = tiny_config();
  const CropPair& p = real_pair();
  auto coarse_of = [&](const CotregConfig& cfg) {
    const CotregModel model = cotreg_model_make(cfg);
    ag::Tape tape;
    ag::NoGradGuard ng(tape);
    return cotreg_match(model, cotreg_forward(tape, model, p.source.points, p.target.points)).coarse;
  };
  const auto base = coarse_of(c);
  c.overlap_marginals = false;
  const auto uniform = coarse_of(c);
  c.overlap_marginals = true;
  c.structural_matching = false;
  const auto pm_only = coarse_of(c);
  auto same = [](const std::vector<CoarseMatch>& x, const std::vector<CoarseMatch>& y) {
    if (x.size() != y.size()) return false;
    for (size_t k = 0; k < x.size(); ++k)
      if (x[k].i != y[k].i || x[k].j != y[k].j || x[k].score != y[k].score) return false;
    return true;
  };
  EXPECT_FALSE(same(base, uniform));
  EXPECT_FALSE(same(base, pm_only));
}

// The fine level (Sec. 3.7) recomputed for the most confident coarse match: the coupled OT of
// the two truncated patches' descriptors, with their points' overlap scores as the marginals (1
// with OS off) and xi2 = 0 with SM off; the correspondences are the row and column argmaxes
// (the mutual ones with kMutual), each with confidence exp(log G - max log G) x the coarse
// score. And the coarse matches are mutual (Eq. 18): no superpoint is in two of them.
TEST(Cotreg, FineLevelIsTheCoupledOtOfEachMatchedPatchPair) {
  const CropPair& p = real_pair();
  for (int variant = 0; variant < 4; ++variant) {
    CotregConfig c = tiny_config();
    if (variant == 1) c.overlap_marginals = false;
    if (variant == 2) c.structural_matching = false;
    CotregMatchOptions mo;
    if (variant == 3) mo.fine_extraction = FineExtraction::kMutual;
    const CotregModel model = cotreg_model_make(c);
    ag::Tape tape;
    ag::NoGradGuard ng(tape);
    const CotregForward f = cotreg_forward(tape, model, p.source.points, p.target.points);
    const CotregMatches m = cotreg_match(model, f, mo);
    ASSERT_FALSE(m.coarse.empty());
    std::set<int32_t> is, js;
    for (const auto& cm : m.coarse) {
      EXPECT_TRUE(is.insert(cm.i).second) << "source superpoint " << cm.i << " in two coarse matches";
      EXPECT_TRUE(js.insert(cm.j).second) << "target superpoint " << cm.j << " in two coarse matches";
    }
    const CoarseMatch& cm = m.coarse[0];
    const Patches ps = patches_partition(f.src_points, f.src_nodes), pt = patches_partition(f.tgt_points, f.tgt_nodes);
    std::vector<float> prob(static_cast<size_t>(f.point_logits.numel()));
    for (size_t k = 0; k < prob.size(); ++k) prob[k] = 1.f / (1.f + std::exp(-f.point_logits.data()[k]));
    const std::vector<int32_t> P = patch_truncate(ps.members[cm.i], prob.data(), c.patch_k);
    const std::vector<int32_t> Q = patch_truncate(pt.members[cm.j], prob.data() + f.n_src, c.patch_k);
    ASSERT_FALSE(P.empty() || Q.empty());
    ot::Mat<double> Fi(P.size(), 32), Fj(Q.size(), 32), Xi(P.size(), 3), Xj(Q.size(), 3);
    ot::Vec<double> mu(P.size()), nu(Q.size());
    for (size_t k = 0; k < P.size(); ++k) {
      for (int d = 0; d < 32; ++d) Fi(k, d) = f.point_feats.data()[P[k] * 32 + d];
      Xi.row(k) = f.src_points.row(P[k]).cast<double>();
      mu[k] = c.overlap_marginals ? prob[P[k]] : 1.0;
    }
    for (size_t k = 0; k < Q.size(); ++k) {
      for (int d = 0; d < 32; ++d) Fj(k, d) = f.point_feats.data()[(f.n_src + Q[k]) * 32 + d];
      Xj.row(k) = f.tgt_points.row(Q[k]).cast<double>();
      nu[k] = c.overlap_marginals ? prob[f.n_src + Q[k]] : 1.0;
    }
    ot::CoupledOtOptions o = c.fine_ot;
    if (!c.structural_matching) o.xi2 = 0;
    const auto r = ot::coupled_ot<double>(ot::cost_feature(Fi, Fj), ot::cost_structure(Xi, Fi, c.lambda),
                                          ot::cost_structure(Xj, Fj, c.lambda), mu, nu, o);
    ASSERT_EQ(r.status, ot::CoupledStatus::Ok);
    const double mx = r.log_plan.maxCoeff();
    std::map<std::pair<int32_t, int32_t>, float> want;
    auto add = [&](const std::vector<ot::Match<double>>& list) {
      for (const auto& e : list) want[{P[e.i], Q[e.j]}] = static_cast<float>(std::exp(e.score - mx) * cm.score);
    };
    if (mo.fine_extraction == FineExtraction::kMutual) {
      add(ot::extract_mutual(r.log_plan, ot::PlanScale::Log));
    } else {
      add(ot::extract_row_argmax(r.log_plan, ot::PlanScale::Log));
      add(ot::extract_col_argmax(r.log_plan, ot::PlanScale::Log));
    }
    std::map<std::pair<int32_t, int32_t>, float> got;
    for (size_t k = 0; k < m.score.size(); ++k)
      if (m.patch[k] == 0) got[{m.src_index[k], m.tgt_index[k]}] = m.score[k];
    ASSERT_EQ(got.size(), want.size()) << "variant " << variant;
    for (const auto& [pair, score] : want) {
      ASSERT_TRUE(got.count(pair)) << "variant " << variant << ": (" << pair.first << ", " << pair.second << ") missing";
      EXPECT_NEAR(got[pair], score, 1e-5f * score) << "variant " << variant;
    }
  }
}

// PE off (the ablation switch): the positional encoding's weights do not reach the superpoint
// features; on, they do. Its weights are trainable parameters (saved with the model).
TEST(Cotreg, PositionalEncodingSwitchDecidesWhetherItsWeightsMatter) {
  const CropPair& p = real_pair();
  for (const bool pe : {true, false}) {
    CotregConfig c = tiny_config();
    c.positional_encoding = pe;
    CotregModel model = cotreg_model_make(c);
    auto feats = [&] {
      ag::Tape tape;
      ag::NoGradGuard ng(tape);
      return cotreg_forward(tape, model, p.source.points, p.target.points).node_feats_src.to_vector();
    };
    const std::vector<float> before = feats();
    size_t pe_params = 0;
    nn::NamedParams params = cotreg_model_parameters(model);  // shares the model's storage
    for (size_t k = 0; k < params.names.size(); ++k) {
      if (params.names[k].rfind("pe.", 0) != 0) continue;
      ++pe_params;
      for (int64_t t = 0; t < params.tensors[k].numel(); ++t) params.tensors[k].data()[t] += 0.5f;
    }
    EXPECT_GT(pe_params, 0u);
    const std::vector<float> after = feats();
    if (pe) {
      EXPECT_NE(before, after);
    } else {
      EXPECT_EQ(before, after);
    }
  }
}

// The network treats the two clouds alike: swapping them swaps the per-point overlap logits
// (the decoder reads each cloud's own coarse overlap) and the descriptors.
TEST(Cotreg, SwappingTheCloudsSwapsThePointOutputs) {
  const CotregModel model = cotreg_model_make(tiny_config());
  const CropPair& p = real_pair();
  ag::Tape tape;
  ag::NoGradGuard ng(tape);
  const CotregForward ab = cotreg_forward(tape, model, p.source.points, p.target.points);
  const CotregForward ba = cotreg_forward(tape, model, p.target.points, p.source.points);
  ASSERT_NE(ab.ns_src, ab.ns_tgt);  // else a mix-up of the two clouds' superpoints could go unseen
  const int64_t na = ab.n_src, nb = ab.n_tgt;
  double worst = 0;
  for (int64_t i = 0; i < na; ++i) worst = std::max(worst, double(std::abs(ab.point_logits.data()[i] - ba.point_logits.data()[nb + i])));
  for (int64_t i = 0; i < nb; ++i) worst = std::max(worst, double(std::abs(ab.point_logits.data()[na + i] - ba.point_logits.data()[i])));
  EXPECT_LT(worst, 1e-4);
}

TEST(Cotreg, RejectsEmptyAndNonFiniteClouds) {
  const CotregModel model = cotreg_model_make(tiny_config());
  ag::Tape tape;
  const CropPair& p = real_pair();
  const std::string msg = test::error_message(
      [&] { cotreg_forward(tape, model, PointsF(0, 3), p.target.points, "empty-pair"); });
  EXPECT_NE(msg.find("empty-pair"), std::string::npos) << msg;
  PointsF bad = p.target.points;
  bad(3, 1) = NAN;
  EXPECT_THROW(cotreg_forward(tape, model, p.source.points, bad), Error);
  CotregConfig c = tiny_config();
  c.heads = 5;
  EXPECT_THROW(c.validate(), Error);
}

}  // namespace
}  // namespace cotreg

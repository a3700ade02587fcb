#include "pipeline/train/validation.h"

#include <chrono>
#include <filesystem>

#include "common/check.h"
#include "pipeline/metrics/metrics.h"

namespace cotreg {

void ValidationOptions::validate() const {
  COTREG_CHECK(every_epochs >= 1, "validation: every_epochs must be >= 1, got " << every_epochs);
  COTREG_CHECK(max_pairs >= 0, "validation: max_pairs must be >= 0, got " << max_pairs);
  reg.validate();
}

Dataset validation_dataset_open(const ValidationOptions& opts) {
  opts.validate();
  COTREG_CHECK(opts.enabled(), "validation: no dataset given");
  Dataset ds = dataset_open(opts.dataset);
  if (opts.max_pairs > 0 && ds.pairs.size() > static_cast<size_t>(opts.max_pairs))
    ds.pairs.resize(opts.max_pairs);
  COTREG_CHECK(!ds.pairs.empty(), opts.dataset << ": the validation dataset has no pairs");
  for (const PairEntry& e : ds.pairs)
    COTREG_CHECK(e.has_gt, opts.dataset << ": validation pair " << e.source << " -> " << e.target
                                        << " has no ground truth");
  return ds;
}

ValidationResult train_validate(const CotregModel& model, const ValidationOptions& opts) {
  const auto t0 = std::chrono::steady_clock::now();
  const Dataset ds = validation_dataset_open(opts);
  ValidationResult res;
  std::vector<ThreeDMatchPairOutcome> outcomes;
  double ir_sum = 0;
  for (const PairEntry& e : ds.pairs) {
    ValidationPair vp;
    vp.name = std::filesystem::path(e.source).filename().string() + "->" + std::filesystem::path(e.target).filename().string();
    try {
      const LearnedPairEvaluation ev = register_learned_evaluate(model, e, ds, opts.reg);
      const RegisterResult& r = ev.reg;
      const PairMetrics& m = ev.metrics;
      vp.ok = r.ok;
      vp.inlier_ratio = m.inlier_ratio;
      vp.rmse_m = m.rmse_m;
      vp.rre_deg = m.rre_deg;
      vp.rte_m = m.rte_m;
      vp.success_rmse = r.ok && m.success_rmse;
      vp.has_info = m.has_info;
      vp.success_rr = r.ok && m.success_rr;
      vp.correspondences = ev.correspondences;
      ++res.evaluated;
      ir_sum += vp.inlier_ratio;
      res.success_rmse += vp.success_rmse;
      // A pair list's pairs have no scene: one scene "", so the FMR is the share of pairs.
      outcomes.push_back({e.scene, e.target_id, e.source_id, m.has_info, r.ok ? m.error2 : 1e30, m.inlier_ratio});
    } catch (const std::exception& ex) {
      vp.error = ex.what();
      ++res.errors;
      // Still in the recalls' denominators, as a failure (no pose, IR 0).
      outcomes.push_back({e.scene, e.target_id, e.source_id,
                          ds.info.count({e.scene, e.target_id, e.source_id}) > 0, 1e30, 0.0});
    }
    res.pairs.push_back(vp);
  }
  if (res.evaluated + res.errors > 0) res.mean_ir = ir_sum / (res.evaluated + res.errors);
  if (!outcomes.empty()) {
    res.fmr = metrics_feature_matching_recall(outcomes).mean_over_scenes;
    const RecallSummary rr = metrics_3dmatch_recall(outcomes);
    if (rr.counted > 0) {
      res.rr_official = rr.mean_over_scenes;
      res.rr_counted = rr.counted;
      res.rr_succeeded = rr.succeeded;
    }
  }
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace cotreg

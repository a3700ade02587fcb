#include "experiments/ablation/ablation_pair.h"

#include "common/check.h"
#include "pipeline/model/register_learned.h"

namespace cotreg {

void ablation_apply_switches(const AblationRowSpec& row, CotregModel* model) {
  COTREG_CHECK(model->config.positional_encoding == row.pe,
               row.model_path << ": positional_encoding is " << model->config.positional_encoding
                              << ", the row needs " << row.pe);
  model->config.overlap_marginals = row.os;
  model->config.structural_matching = row.sm;
}

nlohmann::json ablation_evaluate_pair(const CotregModel& model, const PairEntry& e,
                                      const Dataset& ds, int samples, uint64_t seed) {
  LearnedRegisterOptions lo;
  lo.num_samples = samples;
  lo.ransac.seed = seed;  // --seed (run.json's config holds it, so a resume cannot mix seeds)
  const LearnedPairEvaluation ev = register_learned_evaluate(model, e, ds, lo);
  const RegisterResult& reg = ev.reg;
  const PairMetrics& m = ev.metrics;
  return {{"ok", reg.ok},
          {"status", reg.status},
          {"correspondences", ev.correspondences},
          {"inlier_ratio", m.inlier_ratio},
          {"has_info", m.has_info},
          {"error2", m.error2},
          {"rre_deg", m.rre_deg},
          {"rte_m", m.rte_m},
          {"rmse_m", m.rmse_m},
          {"success_rr", reg.ok && m.success_rr},
          {"seconds", reg.t_total}};
}

}  // namespace cotreg

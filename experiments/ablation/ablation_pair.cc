#include "experiments/ablation/ablation_pair.h"

#include "pipeline/io/cloud_io.h"
#include "pipeline/metrics/metrics.h"
#include "pipeline/model/register_learned.h"
#include "pipeline/registration/matching.h"

namespace cotreg {

nlohmann::json ablation_evaluate_pair(const CotregModel& model, const PairEntry& e,
                                      const Dataset& ds, int samples, uint64_t seed) {
  LearnedRegisterOptions lo;
  lo.num_samples = samples;
  lo.ransac.seed = seed;  // --seed (run.json's config holds it, so a resume cannot mix seeds)
  const LocalCloud src = cloud_read_local(e.source), tgt = cloud_read_local(e.target);
  const RegisterResult reg = register_learned(model, src.cloud, tgt.cloud, lo);
  PointsF cs, ct;
  correspondences_points(reg.src.down.points, reg.tgt.down.points, reg.matches.corr, &cs, &ct);
  const auto it = ds.info.find({e.scene, e.target_id, e.source_id});
  const PairMetrics m =
      metrics_evaluate_pair_about(src.origin, tgt.origin, src.cloud.points, reg.T, e.T, cs, ct,
                                  it == ds.info.end() ? nullptr : &it->second);
  return {{"ok", reg.ok},
          {"status", reg.status},
          {"correspondences", cs.rows()},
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

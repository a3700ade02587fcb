// One registration of the ablation experiment (ablation.cc): the learned path on one 3DMatch
// pair with the model's switches as set, scored as `cotreg eval` scores it. A library so
// tests/experiments/ablation can check it.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>

#include "experiments/ablation/ablation_table.h"
#include "pipeline/io/datasets.h"
#include "pipeline/model/cotreg.h"

namespace cotreg {

// Registers e (clouds read about their origins) with `samples` top-n correspondences and RANSAC
// seeded with `seed`, scored against e.T and ds's gt.info record of the pair (if any): the item
// {"ok", "status", "correspondences", "inlier_ratio", "has_info", "error2", "rre_deg", "rte_m",
// "rmse_m", "success_rr", "seconds"}. No pose is no success (success_rr false).
// Sets the row's OS and SM switches on `model` (eval-time switches of CotregConfig); throws
// cotreg::Error naming the row's model file when the model's positional encoding is not the row's
// PE (that switch changes the network: the row needs weights trained so).
void ablation_apply_switches(const AblationRowSpec& row, CotregModel* model);

nlohmann::json ablation_evaluate_pair(const CotregModel& model, const PairEntry& e,
                                      const Dataset& ds, int samples, uint64_t seed);

}  // namespace cotreg

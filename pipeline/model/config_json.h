// CotregConfig <-> JSON. A config is a preset ("3dmatch" or "cpu-small") plus overrides of the
// fields below; unknown keys are errors (a typo must not silently train the wrong model).
//
//   {"preset": "cpu-small", "seed": 0, "positional_encoding": true, "overlap_marginals": true,
//    "structural_matching": true, "patch_k": 32, "train_coarse_samples": 64, "lambda": 0.1,
//    "overlap_radius": 0.075, "pos_radius": 0.075, "neg_radius": 0.2, "first_voxel": 0.05,
//    "first_feats": 64, "bottleneck": 128, "num_stages": 4, "neighbor_limits": [38, 36, 36, 38],
//    "coarse_ot": {"eps": 0.001, "tau": 5, "n_inner": 100, "n_outer": 20, "xi1": 1, "xi2": 1},
//    "fine_ot": {...}, "coarse_log_scale": 24, "fine_log_scale": 24}
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "pipeline/model/cotreg.h"

namespace cotreg {

// Throws cotreg::Error naming `what` (a file name) and the bad key or value.
CotregConfig cotreg_config_from_json(const nlohmann::json& j, const std::string& what);
// Every overridable field, so from_json(to_json(c)) == c for configs built this way.
nlohmann::json cotreg_config_to_json(const CotregConfig& c);

}  // namespace cotreg

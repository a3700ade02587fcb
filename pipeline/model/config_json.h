// CotregConfig <-> JSON. A config is a preset ("3dmatch" or "cpu-small") plus overrides of the
// fields below; unknown keys are errors (a typo must not silently train the wrong model).
//
//   {"preset": "cpu-small", "seed": 0, "positional_encoding": true, "overlap_marginals": true,
//    "structural_matching": true, "patch_k": 32, "train_coarse_samples": 64, "lambda": 0.1,
//    "overlap_radius": 0.075, "pos_radius": 0.075, "neg_radius": 0.2, "first_voxel": 0.05,
//    "first_feats": 64, "bottleneck": 128, "num_stages": 4, "neighbor_limits": [38, 36, 36, 38],
//    "coarse_ot": {"eps": 0.001, "tau": 5, "n_inner": 100, "n_outer": 20, "xi1": 1, "xi2": 1},
//    "fine_ot": {...}, "coarse_log_scale": 24, "fine_log_scale": 24, "rotation_search": "none"}
// (rotation_search is written only when it is not "none").
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/model/cotreg.h"

namespace cotreg {

// Helpers shared by every JSON config reader (model and training configs).
[[noreturn]] void json_fail(const std::string& what, const std::string& msg);
// Every key of object `j` must be in `allowed`; `where` prefixes names in messages ("crop.").
void json_check_keys(const nlohmann::json& j, const std::vector<std::string>& allowed, const std::string& what,
                     const std::string& where);
// out = j[key] when present; a value of the wrong type is an error naming the key.
template <typename V>
void json_read(const nlohmann::json& j, const char* key, V& out, const std::string& what, const std::string& where = "") {
  if (!j.contains(key)) return;
  try {
    out = j.at(key).get<V>();
  } catch (const nlohmann::json::exception&) {
    json_fail(what, "key '" + where + key + "' has the wrong type (" + j.at(key).dump() + ")");
  }
}

// Throws cotreg::Error naming `what` (a file name) and the bad key or value.
CotregConfig cotreg_config_from_json(const nlohmann::json& j, const std::string& what);
// Inference-time override of a loaded model's OT solvers, e.g.
// {"coarse_ot": {"eps": 0.01, "n_inner": 1000, "inner_tol": 1e-6}}: only "coarse_ot" and
// "fine_ot" with the keys above plus "inner_tol", and "overlap_marginals" (false: uniform OT
// marginals). The network's weights do not depend on any of them: training never runs the OT.
// Throws cotreg::Error naming `what` on another key, a wrong type or an invalid value.
void cotreg_config_override_ot(CotregConfig& c, const nlohmann::json& j, const std::string& what);
// Every overridable field, so from_json(to_json(c)) == c for configs built this way.
nlohmann::json cotreg_config_to_json(const CotregConfig& c);

}  // namespace cotreg

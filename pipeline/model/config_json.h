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

#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/model/cotreg.h"

namespace cotreg {

// Helpers shared by every JSON config reader (model and training configs).
[[noreturn]] void json_fail(const std::string& what, const std::string& msg);
// Every key of object `j` must be in `allowed`; `where` prefixes names in messages ("crop.").
void json_check_keys(const nlohmann::json& j, const std::vector<std::string>& allowed, const std::string& what,
                     const std::string& where);
namespace json_detail {
template <typename T>
constexpr bool kIsInteger = std::is_integral_v<T> && !std::is_same_v<T, bool>;
template <typename T>
struct IntegerList : std::false_type {};
template <typename T, typename A>
struct IntegerList<std::vector<T, A>> : std::bool_constant<kIsInteger<T>> {};

// Refuses (naming the key) a value that is not a JSON integer within I's range.
template <typename I>
void expect_integer(const nlohmann::json& v, const std::string& name, const std::string& what) {
  if (!v.is_number_integer()) json_fail(what, "key '" + name + "' must be an integer (got " + v.dump() + ")");
  const bool fits = v.is_number_unsigned()
                        ? v.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<I>::max())
                        : std::is_signed_v<I> && v.get<int64_t>() >= static_cast<int64_t>(std::numeric_limits<I>::min());
  if (!fits)
    json_fail(what, "key '" + name + "' is out of range: " + v.dump() + " not in [" + std::to_string(std::numeric_limits<I>::min()) +
                        ", " + std::to_string(std::numeric_limits<I>::max()) + "]");
}
}  // namespace json_detail

// out = j[key] when present; a value of the wrong type is an error naming the key. An integer
// field (or list of them) takes only JSON integers within its type's range: nlohmann's get<int>
// would truncate 0.5 to 0 and convert 1e300 with undefined behaviour.
template <typename V>
void json_read(const nlohmann::json& j, const char* key, V& out, const std::string& what, const std::string& where = "") {
  if (!j.contains(key)) return;
  const nlohmann::json& v = j.at(key);
  if constexpr (json_detail::kIsInteger<V>) {
    json_detail::expect_integer<V>(v, where + key, what);
  } else if constexpr (json_detail::IntegerList<V>::value) {
    if (v.is_array())
      for (size_t i = 0; i < v.size(); ++i)
        json_detail::expect_integer<typename V::value_type>(v[i], where + key + "[" + std::to_string(i) + "]", what);
  }
  try {
    out = v.get<V>();
  } catch (const nlohmann::json::exception&) {
    json_fail(what, "key '" + where + key + "' has the wrong type (" + v.dump() + ")");
  }
}

// Throws cotreg::Error naming `what` (a file name) and the bad key or value.
CotregConfig cotreg_config_from_json(const nlohmann::json& j, const std::string& what);
// Inference-time override of a loaded model's OT solvers, e.g.
// {"coarse_ot": {"eps": 0.01, "n_inner": 1000, "inner_tol": 1e-6}}: only "coarse_ot" and
// "fine_ot" with the keys above plus "inner_tol", and "overlap_marginals" (false: uniform OT
// marginals). The network's weights do not depend on any of them: training never runs the OT.
// Throws cotreg::Error naming `what` on another key, a wrong type or an invalid value (and the
// solver, coarse_ot or fine_ot); c is then unchanged.
void cotreg_config_override_ot(CotregConfig& c, const nlohmann::json& j, const std::string& what);
// Every overridable field, so from_json(to_json(c)) == c for configs built this way.
nlohmann::json cotreg_config_to_json(const CotregConfig& c);

}  // namespace cotreg

#include "pipeline/model/config_json.h"

#include <algorithm>
#include <string>
#include <utility>

#include "common/check.h"

namespace cotreg {

using nlohmann::json;

void json_fail(const std::string& what, const std::string& msg) { throw Error(what + ": " + msg); }

void json_check_keys(const json& j, const std::vector<std::string>& allowed, const std::string& what,
                     const std::string& where) {
  // where: "" (the top level) or "crop." (a nested object)
  if (!j.is_object())
    json_fail(what, (where.empty() ? std::string("the config") : "'" + where.substr(0, where.size() - 1) + "'") +
                        " must be a JSON object (got " + j.dump().substr(0, 40) + ")");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (std::find(allowed.begin(), allowed.end(), it.key()) == allowed.end())
      json_fail(what, "unknown key '" + where + it.key() + "'");
}

namespace {

// inference: also "inner_tol" (convergence-based inner stopping), which only the inference
// override accepts: training's unrolled gradient is defined for a fixed iteration count.
void read_ot(const json& j, ot::CoupledOtOptions& o, const std::string& what, const std::string& where,
             bool inference = false) {
  std::vector<std::string> keys = {"eps", "tau", "n_inner", "n_outer", "xi1", "xi2"};
  if (inference) keys.push_back("inner_tol");
  json_check_keys(j, keys, what, where);
  json_read(j, "inner_tol", o.inner_tol, what, where);
  json_read(j, "eps", o.eps, what, where);
  json_read(j, "tau", o.tau, what, where);
  json_read(j, "n_inner", o.n_inner, what, where);
  json_read(j, "n_outer", o.n_outer, what, where);
  json_read(j, "xi1", o.xi1, what, where);
  json_read(j, "xi2", o.xi2, what, where);
}

json ot_json(const ot::CoupledOtOptions& o) {
  return {{"eps", o.eps}, {"tau", o.tau}, {"n_inner", o.n_inner}, {"n_outer", o.n_outer}, {"xi1", o.xi1}, {"xi2", o.xi2}};
}

}  // namespace

void cotreg_config_override_ot(CotregConfig& c, const json& j, const std::string& what) {
  CotregConfig d = c;  // c changes only once the whole override is read and valid
  json_check_keys(j, {"coarse_ot", "fine_ot", "overlap_marginals"}, what, "");
  json_read(j, "overlap_marginals", d.overlap_marginals, what);
  if (j.contains("coarse_ot")) read_ot(j.at("coarse_ot"), d.coarse_ot, what, "coarse_ot.", true);
  if (j.contains("fine_ot")) read_ot(j.at("fine_ot"), d.fine_ot, what, "fine_ot.", true);
  for (const auto& [o, name] : {std::pair{&d.coarse_ot, "coarse_ot"}, std::pair{&d.fine_ot, "fine_ot"}}) {
    try {
      o->validate();
    } catch (const Error& e) {
      json_fail(what, std::string(name) + ": " + e.what());
    }
  }
  c = std::move(d);
}

CotregConfig cotreg_config_from_json(const json& j, const std::string& what) {
  json_check_keys(j,
             {"preset", "seed", "positional_encoding", "overlap_marginals", "structural_matching", "patch_k",
              "train_coarse_samples", "lambda", "overlap_radius", "pos_radius", "neg_radius", "first_voxel",
              "first_feats", "bottleneck", "num_stages", "neighbor_limits", "coarse_ot", "fine_ot",
              "coarse_log_scale", "fine_log_scale", "rotation_search"},
             what, "");
  std::string preset = "cpu-small";
  json_read(j, "preset", preset, what);
  CotregConfig c;
  if (preset == "3dmatch") c = CotregConfig::threedmatch();
  else if (preset == "cpu-small") c = CotregConfig::cpu_small();
  else json_fail(what, "unknown preset '" + preset + "' (expected \"3dmatch\" or \"cpu-small\")");
  json_read(j, "seed", c.seed, what);
  json_read(j, "positional_encoding", c.positional_encoding, what);
  json_read(j, "overlap_marginals", c.overlap_marginals, what);
  json_read(j, "structural_matching", c.structural_matching, what);
  json_read(j, "patch_k", c.patch_k, what);
  json_read(j, "train_coarse_samples", c.train_coarse_samples, what);
  json_read(j, "lambda", c.lambda, what);
  json_read(j, "overlap_radius", c.overlap_radius, what);
  json_read(j, "pos_radius", c.pos_radius, what);
  json_read(j, "neg_radius", c.neg_radius, what);
  json_read(j, "first_voxel", c.backbone.pyramid.first_voxel, what);
  json_read(j, "first_feats", c.backbone.first_feats, what);
  json_read(j, "bottleneck", c.backbone.bottleneck, what);
  const int stages_before = c.backbone.pyramid.num_stages;
  json_read(j, "num_stages", c.backbone.pyramid.num_stages, what);
  if (c.backbone.pyramid.num_stages != stages_before && !j.contains("neighbor_limits"))
    c.backbone.pyramid.neighbor_limits.resize(c.backbone.pyramid.num_stages, c.backbone.pyramid.neighbor_limits.back());
  json_read(j, "neighbor_limits", c.backbone.pyramid.neighbor_limits, what);
  if (j.contains("coarse_ot")) read_ot(j.at("coarse_ot"), c.coarse_ot, what, "coarse_ot.");
  if (j.contains("fine_ot")) read_ot(j.at("fine_ot"), c.fine_ot, what, "fine_ot.");
  json_read(j, "coarse_log_scale", c.coarse_circle.log_scale, what);
  json_read(j, "fine_log_scale", c.fine_circle.log_scale, what);
  json_read(j, "rotation_search", c.rotation_search, what);
  c.name = preset;
  try {
    c.validate();
  } catch (const Error& e) {
    json_fail(what, e.what());
  }
  return c;
}

json cotreg_config_to_json(const CotregConfig& c) {
  json j = {{"preset", c.name},
            {"seed", c.seed},
            {"positional_encoding", c.positional_encoding},
            {"overlap_marginals", c.overlap_marginals},
            {"structural_matching", c.structural_matching},
            {"patch_k", c.patch_k},
            {"train_coarse_samples", c.train_coarse_samples},
            {"lambda", c.lambda},
            {"overlap_radius", c.overlap_radius},
            {"pos_radius", c.pos_radius},
            {"neg_radius", c.neg_radius},
            {"first_voxel", c.backbone.pyramid.first_voxel},
            {"first_feats", c.backbone.first_feats},
            {"bottleneck", c.backbone.bottleneck},
            {"num_stages", c.backbone.pyramid.num_stages},
            {"neighbor_limits", c.backbone.pyramid.neighbor_limits},
            {"coarse_ot", ot_json(c.coarse_ot)},
            {"fine_ot", ot_json(c.fine_ot)},
            {"coarse_log_scale", c.coarse_circle.log_scale},
            {"fine_log_scale", c.fine_circle.log_scale}};
  // Written only when set, so model files from before the key load and save as they were.
  if (c.rotation_search != "none") j["rotation_search"] = c.rotation_search;
  return j;
}

}  // namespace cotreg

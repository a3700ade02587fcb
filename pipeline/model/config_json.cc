#include "pipeline/model/config_json.h"

#include <set>

#include "common/check.h"

namespace cotreg {

using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& what, const std::string& msg) { throw Error(what + ": " + msg); }

void check_keys(const json& j, const std::set<std::string>& allowed, const std::string& what, const std::string& where) {
  if (!j.is_object()) fail(what, where + " must be a JSON object");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!allowed.count(it.key())) fail(what, "unknown key '" + where + it.key() + "'");
}

template <typename V>
void read(const json& j, const char* key, V& out, const std::string& what, const std::string& where = "") {
  if (!j.contains(key)) return;
  try {
    out = j.at(key).get<V>();
  } catch (const json::exception&) {
    fail(what, "key '" + where + key + "' has the wrong type (" + j.at(key).dump() + ")");
  }
}

void read_ot(const json& j, ot::CoupledOtOptions& o, const std::string& what, const std::string& where) {
  check_keys(j, {"eps", "tau", "n_inner", "n_outer", "xi1", "xi2"}, what, where);
  read(j, "eps", o.eps, what, where);
  read(j, "tau", o.tau, what, where);
  read(j, "n_inner", o.n_inner, what, where);
  read(j, "n_outer", o.n_outer, what, where);
  read(j, "xi1", o.xi1, what, where);
  read(j, "xi2", o.xi2, what, where);
}

json ot_json(const ot::CoupledOtOptions& o) {
  return {{"eps", o.eps}, {"tau", o.tau}, {"n_inner", o.n_inner}, {"n_outer", o.n_outer}, {"xi1", o.xi1}, {"xi2", o.xi2}};
}

}  // namespace

CotregConfig cotreg_config_from_json(const json& j, const std::string& what) {
  check_keys(j,
             {"preset", "seed", "positional_encoding", "overlap_marginals", "structural_matching", "patch_k",
              "train_coarse_samples", "lambda", "overlap_radius", "pos_radius", "neg_radius", "first_voxel",
              "first_feats", "bottleneck", "num_stages", "neighbor_limits", "coarse_ot", "fine_ot",
              "coarse_log_scale", "fine_log_scale"},
             what, "");
  std::string preset = "cpu-small";
  read(j, "preset", preset, what);
  CotregConfig c;
  if (preset == "3dmatch") c = CotregConfig::threedmatch();
  else if (preset == "cpu-small") c = CotregConfig::cpu_small();
  else fail(what, "unknown preset '" + preset + "' (expected \"3dmatch\" or \"cpu-small\")");
  read(j, "seed", c.seed, what);
  read(j, "positional_encoding", c.positional_encoding, what);
  read(j, "overlap_marginals", c.overlap_marginals, what);
  read(j, "structural_matching", c.structural_matching, what);
  read(j, "patch_k", c.patch_k, what);
  read(j, "train_coarse_samples", c.train_coarse_samples, what);
  read(j, "lambda", c.lambda, what);
  read(j, "overlap_radius", c.overlap_radius, what);
  read(j, "pos_radius", c.pos_radius, what);
  read(j, "neg_radius", c.neg_radius, what);
  read(j, "first_voxel", c.backbone.pyramid.first_voxel, what);
  read(j, "first_feats", c.backbone.first_feats, what);
  read(j, "bottleneck", c.backbone.bottleneck, what);
  const int stages_before = c.backbone.pyramid.num_stages;
  read(j, "num_stages", c.backbone.pyramid.num_stages, what);
  if (c.backbone.pyramid.num_stages != stages_before && !j.contains("neighbor_limits"))
    c.backbone.pyramid.neighbor_limits.resize(c.backbone.pyramid.num_stages, c.backbone.pyramid.neighbor_limits.back());
  read(j, "neighbor_limits", c.backbone.pyramid.neighbor_limits, what);
  if (j.contains("coarse_ot")) read_ot(j.at("coarse_ot"), c.coarse_ot, what, "coarse_ot.");
  if (j.contains("fine_ot")) read_ot(j.at("fine_ot"), c.fine_ot, what, "fine_ot.");
  read(j, "coarse_log_scale", c.coarse_circle.log_scale, what);
  read(j, "fine_log_scale", c.fine_circle.log_scale, what);
  c.name = preset;
  try {
    c.validate();
  } catch (const Error& e) {
    fail(what, e.what());
  }
  return c;
}

json cotreg_config_to_json(const CotregConfig& c) {
  return {{"preset", c.name},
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
}

}  // namespace cotreg

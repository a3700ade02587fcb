#include "pipeline/eval/eval_table.h"

#include <dirent.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <numeric>

#include "autograd/tape.h"
#include "common/check.h"
#include "nn/checkpoint.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/metrics/metrics.h"
#include "pipeline/model/register_learned.h"

namespace cotreg {

const char* const kEvalMethodFpfh = "fpfh";

std::string eval_method_id(Matcher m) { return std::string("cotreg-") + matcher_name(m); }


void EvalTableOptions::validate() const {
  COTREG_CHECK(!samples.empty(), "eval table: samples must not be empty");
  for (int n : samples) COTREG_CHECK(n > 0, "eval table: every #samples must be > 0, got " << n);
  COTREG_CHECK(!matchers.empty() || fpfh, "eval table: no method (no matcher and no FPFH row)");
  COTREG_CHECK(!estimators.empty(), "eval table: estimators must not be empty");
  ransac.validate();
  lgr.validate();
  fpfh_options.validate();
  COTREG_CHECK(ir_threshold > 0, "eval table: ir_threshold must be > 0, got " << ir_threshold);
  COTREG_CHECK(fmr_threshold >= 0 && fmr_threshold < 1,
               "eval table: fmr_threshold must be in [0, 1), got " << fmr_threshold);
  COTREG_CHECK(rmse_threshold > 0,
               "eval table: rmse_threshold must be > 0, got " << rmse_threshold);
  COTREG_CHECK(max_coarse >= 0, "eval table: max_coarse must be >= 0, got " << max_coarse);
  RotationSearchOptions search;  // the learned rows' search, checked once by its own rules
  search.group = rotation_group;
  search.selection_samples = rotation_selection_samples;
  search.spin_deg = rotation_spin_deg;
  search.validate();
  COTREG_CHECK(coarse_radius >= 0 && std::isfinite(coarse_radius),
               "eval table: coarse_radius must be >= 0, got " << coarse_radius);
}

namespace {
double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string digest_of(const PointsF& src, const PointsF& tgt, const std::vector<float>& w) {
  std::string bytes;
  bytes.append(reinterpret_cast<const char*>(src.data()), sizeof(float) * src.size());
  bytes.append(reinterpret_cast<const char*>(tgt.data()), sizeof(float) * tgt.size());
  bytes.append(reinterpret_cast<const char*>(w.data()), sizeof(float) * w.size());
  return nn::fnv1a64_hex(bytes);
}

// Poses of every (n, estimator) cell from correspondences ordered best first.
void estimate_cells(EvalMethodInference* m, const EvalTableOptions& opts) {
  m->record.n_corr = static_cast<int>(m->src.rows());
  m->record.digest = digest_of(m->src, m->tgt, m->weight);
  for (int samples : opts.samples) {
    EvalCell cell;
    cell.samples = samples;
    cell.n = std::min(samples, m->record.n_corr);
    const PointsF s = m->src.topRows(cell.n), t = m->tgt.topRows(cell.n);
    Eigen::VectorXd w(cell.n);
    for (int k = 0; k < cell.n; ++k) w[k] = m->weight[k];
    const std::vector<int32_t> groups =
        m->group.empty() ? std::vector<int32_t>{} : std::vector<int32_t>(m->group.begin(), m->group.begin() + cell.n);
    for (Estimator est : opts.estimators) {
      EvalEstimate e;
      e.estimator = est;
      const double t0 = now_s();
      if (m->record.status != "ok") {
        e.status = m->record.status;
      } else {
        RegisterResult res;
        register_estimate(s, t, w, groups, est, {opts.ransac, opts.lgr}, &res);
        e.ok = res.ok;
        e.status = res.status;
        e.T = res.T;
      }
      e.pose_s = now_s() - t0;
      cell.estimates.push_back(e);
    }
    m->record.cells.push_back(std::move(cell));
  }
}

EvalMethodInference learned_method(const CotregModel& model, SearchedMatches&& sm, Matcher matcher,
                                   const EvalTableOptions& opts) {
  EvalMethodInference m;
  m.record.method = eval_method_id(matcher);
  m.record.model_s = sm.match_s + sm.select_s;
  if (opts.rotation_group != RotationGroup::kNone) {
    m.record.hypothesis = sm.hypothesis;
    m.record.hypothesis_inliers = sm.inliers;
    m.record.hypothesis_T = sm.poses;
  }
  const CotregMatches& cm = sm.matches;
  m.record.n_coarse = static_cast<int>(cm.coarse.size());
  m.coarse_src.resize(static_cast<Eigen::Index>(cm.coarse.size()), 3);
  m.coarse_tgt.resize(static_cast<Eigen::Index>(cm.coarse.size()), 3);
  for (size_t k = 0; k < cm.coarse.size(); ++k) {
    m.coarse_src.row(static_cast<Eigen::Index>(k)) = sm.src_nodes.row(cm.coarse[k].i);
    m.coarse_tgt.row(static_cast<Eigen::Index>(k)) = sm.tgt_nodes.row(cm.coarse[k].j);
  }
  const auto& pyr = model.config.backbone.pyramid;
  m.coarse_radius = opts.coarse_radius > 0 ? opts.coarse_radius : pyr.voxel(pyr.num_stages - 1);
  if (cm.coarse_status != ot::CoupledStatus::Ok)
    m.record.status = std::string("coarse OT: ") + ot::to_string(cm.coarse_status);
  m.src = std::move(sm.matches.src);  // sorted by confidence
  m.tgt = std::move(sm.matches.tgt);
  m.weight = std::move(sm.matches.score);
  m.group = std::move(sm.matches.patch);
  return m;
}

EvalMethodInference fpfh_method(const PointCloud& source, const PointCloud& target,
                                const EvalTableOptions& opts) {
  EvalMethodInference m;
  m.record.method = kEvalMethodFpfh;
  const double t0 = now_s();
  const PreparedCloud ps = with_context("the source cloud", [&] { return register_prepare(source, opts.fpfh_options); });
  const PreparedCloud pt = with_context("the target cloud", [&] { return register_prepare(target, opts.fpfh_options); });
  const MatchResult mr = features_match(ps.features, pt.features, opts.fpfh_options.match);
  // Best first: smallest feature distance, ties by source index (features_match order).
  std::vector<size_t> order(mr.corr.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return mr.corr.feature_dist[a] < mr.corr.feature_dist[b];
  });
  Correspondences sorted;
  for (size_t k : order) {
    sorted.src.push_back(mr.corr.src[k]);
    sorted.tgt.push_back(mr.corr.tgt[k]);
    sorted.feature_dist.push_back(mr.corr.feature_dist[k]);
  }
  correspondences_points(ps.down.points, pt.down.points, sorted, &m.src, &m.tgt);
  m.weight.assign(sorted.size(), 1.0f);
  m.record.model_s = now_s() - t0;
  return m;
}
}  // namespace

EvalPairInference eval_table_infer(const CotregModel* model, const PointCloud& source,
                                   const PointCloud& target, const EvalTableOptions& opts) {
  opts.validate();
  EvalPairInference inf;
  inf.n_src_points = source.size();
  inf.n_tgt_points = target.size();
  if (model && !opts.matchers.empty()) {
    const double t0 = now_s();
    const PointCloud s = with_context("the source cloud", [&] { return register_learned_voxelise(*model, source); }),
                     t = with_context("the target cloud", [&] { return register_learned_voxelise(*model, target); });
    std::vector<CotregMatchOptions> mos;
    for (Matcher m : opts.matchers) {
      CotregMatchOptions mo;
      mo.matcher = m;
      mo.fine_extraction = opts.fine_extraction;
      mo.fine_confidence = opts.fine_confidence;
      mo.max_coarse = opts.max_coarse;
      mos.push_back(mo);
    }
    RotationSearchOptions so;
    so.group = opts.rotation_group;
    so.selection_samples = opts.rotation_selection_samples;
    so.spin_deg = opts.rotation_spin_deg;
    so.ransac = opts.ransac;
    if (register_learned_too_few_points(s, t)) {  // no forward pass, no correspondences, no pose
      for (Matcher m : opts.matchers) {
        EvalMethodInference mi;
        mi.record.method = eval_method_id(m);
        mi.record.status = "too_few_points";
        inf.methods.push_back(std::move(mi));
      }
    } else {
      RotationSearchResult search = cotreg_match_rotation_search(*model, s.points, t.points, mos, so, "eval");
      inf.forward_s = now_s() - t0;
      for (const auto& pm : search.per_matcher) inf.forward_s -= pm.match_s + pm.select_s;
      for (size_t k = 0; k < opts.matchers.size(); ++k) {
        EvalMethodInference mi = learned_method(*model, std::move(search.per_matcher[k]), opts.matchers[k], opts);
        mi.record.model_s += inf.forward_s;
        inf.methods.push_back(std::move(mi));
      }
    }
  }
  if (opts.fpfh) inf.methods.push_back(fpfh_method(source, target, opts));
  for (auto& m : inf.methods) estimate_cells(&m, opts);
  return inf;
}

namespace {
// Which pair a record is and how it counts: what an errored record keeps too.
EvalPairRecord record_of(const PairEntry& e, int index, const Eigen::Matrix<double, 6, 6>* info) {
  EvalPairRecord r;
  r.index = index;
  r.source = e.source;
  r.target = e.target;
  r.scene = e.scene;
  r.group = e.benchmark.empty() ? "all" : e.benchmark;
  r.source_id = e.source_id;
  r.target_id = e.target_id;
  r.has_gt = e.has_gt;
  r.has_info = e.has_gt && info != nullptr;
  r.official = r.has_info && e.source_id - e.target_id > 1;
  return r;
}
}  // namespace

EvalPairRecord eval_table_score(const PairEntry& e, int index,
                                const Eigen::Matrix<double, 6, 6>* info, const LocalCloud& source,
                                const Eigen::Vector3d& target_origin, const EvalPairInference& inf,
                                const EvalTableOptions& opts) {
  EvalPairRecord r = record_of(e, index, info);
  r.n_src_points = inf.n_src_points;
  r.n_tgt_points = inf.n_tgt_points;
  r.forward_s = inf.forward_s;
  const Eigen::Matrix4d T_gt = transform_to_local(e.T, source.origin, target_origin);
  Eigen::Matrix<double, 6, 6> info_local;
  if (info) info_local = metrics_3dmatch_info_about(*info, source.origin);
  for (const EvalMethodInference& m : inf.methods) {
    EvalMethodRecord rec = m.record;
    if (e.has_gt && m.coarse_src.rows() > 0) {
      rec.coarse_precision =
          metrics_inlier_ratio(m.coarse_src, m.coarse_tgt, T_gt, m.coarse_radius);
      const Eigen::Index top = std::min<Eigen::Index>(kCoarseTop, m.coarse_src.rows());
      rec.coarse_precision_top = metrics_inlier_ratio(
          m.coarse_src.topRows(top), m.coarse_tgt.topRows(top), T_gt, m.coarse_radius);
    }
    for (EvalCell& cell : rec.cells) {
      if (e.has_gt)
        cell.inlier_ratio = metrics_inlier_ratio(m.src.topRows(cell.n), m.tgt.topRows(cell.n), T_gt,
                                                 opts.ir_threshold);
      for (EvalEstimate& est : cell.estimates) {
        if (!est.ok) continue;
        if (e.has_gt) {
          est.rre_deg = metrics_rre_deg(est.T, T_gt);
          est.rte_m = metrics_rte(est.T, T_gt);
          est.rmse_m = metrics_rmse(source.cloud.points, est.T, T_gt);
          if (r.has_info) {
            est.error2 = metrics_3dmatch_error2(est.T, T_gt, info_local);
            est.success = est.error2 < k3DMatchRecallThreshold2;
          } else {
            est.success = est.rmse_m < opts.rmse_threshold;
          }
        }
        est.T = transform_from_local(est.T, source.origin, target_origin);  // the files' frame
      }
    }
    for (Eigen::Matrix4d& T : rec.hypothesis_T)
      T = transform_from_local(T, source.origin, target_origin);
    r.methods.push_back(std::move(rec));
  }
  return r;
}

// ---------------------------------------------------------------- records <-> JSON

namespace {
nlohmann::json matrix_json(const Eigen::Matrix4d& T) {
  nlohmann::json a = nlohmann::json::array();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) a.push_back(T(i, j));
  return a;
}
Eigen::Matrix4d matrix_of(const nlohmann::json& a) {
  COTREG_CHECK(a.is_array() && a.size() == 16, "record: T must be 16 numbers");
  Eigen::Matrix4d T;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) T(i, j) = a.at(i * 4 + j).get<double>();
  return T;
}
}  // namespace

nlohmann::json eval_record_to_json(const EvalPairRecord& r) {
  nlohmann::json j = {{"index", r.index},         {"source", r.source}, {"target", r.target},
                      {"scene", r.scene},         {"group", r.group},   {"source_id", r.source_id},
                      {"target_id", r.target_id}, {"has_gt", r.has_gt}, {"has_info", r.has_info},
                      {"official", r.official}};
  if (!r.error.empty()) {
    j["error"] = r.error;
    return j;
  }
  j.update({{"n_points", {r.n_src_points, r.n_tgt_points}}, {"forward_s", r.forward_s}});
  nlohmann::json methods = nlohmann::json::array();
  for (const EvalMethodRecord& m : r.methods) {
    nlohmann::json cells = nlohmann::json::array();
    for (const EvalCell& c : m.cells) {
      nlohmann::json ests = nlohmann::json::array();
      for (const EvalEstimate& e : c.estimates)
        ests.push_back({{"estimator", estimator_name(e.estimator)},
                        {"ok", e.ok},
                        {"status", e.status},
                        {"T", matrix_json(e.T)},
                        {"pose_s", e.pose_s},
                        {"rre_deg", e.rre_deg},
                        {"rte_m", e.rte_m},
                        {"rmse_m", e.rmse_m},
                        {"error2", e.error2},
                        {"success", e.success}});
      cells.push_back({{"samples", c.samples},
                       {"n", c.n},
                       {"inlier_ratio", c.inlier_ratio},
                       {"estimates", ests}});
    }
    methods.push_back({{"method", m.method},
                       {"status", m.status},
                       {"model_s", m.model_s},
                       {"n_corr", m.n_corr},
                       {"n_coarse", m.n_coarse},
                       {"coarse_precision", m.coarse_precision},
                       {"coarse_precision_top", m.coarse_precision_top},
                       {"digest", m.digest},
                       {"cells", cells}});
    if (m.hypothesis >= 0) {
      methods.back()["hypothesis"] = m.hypothesis;
      methods.back()["hypothesis_inliers"] = m.hypothesis_inliers;
      nlohmann::json poses = nlohmann::json::array();
      for (const auto& T : m.hypothesis_T) poses.push_back(matrix_json(T));
      methods.back()["hypothesis_T"] = poses;
    }
  }
  j["methods"] = methods;
  return j;
}

EvalPairRecord eval_record_from_json(const nlohmann::json& j) {
  EvalPairRecord r;
  try {
    r.index = j.at("index").get<int>();
    r.source = j.at("source").get<std::string>();
    r.target = j.at("target").get<std::string>();
    if (j.contains("error") && !j.contains("group")) {  // written before session 34: no identity
      r.error = j.at("error").get<std::string>();
      return r;
    }
    r.scene = j.at("scene").get<std::string>();
    r.group = j.at("group").get<std::string>();
    r.source_id = j.at("source_id").get<int>();
    r.target_id = j.at("target_id").get<int>();
    r.has_gt = j.at("has_gt").get<bool>();
    r.has_info = j.at("has_info").get<bool>();
    r.official = j.at("official").get<bool>();
    if (j.contains("error")) {
      r.error = j.at("error").get<std::string>();
      return r;
    }
    r.n_src_points = j.at("n_points").at(0).get<int64_t>();
    r.n_tgt_points = j.at("n_points").at(1).get<int64_t>();
    r.forward_s = j.at("forward_s").get<double>();
    for (const auto& jm : j.at("methods")) {
      EvalMethodRecord m;
      m.method = jm.at("method").get<std::string>();
      m.status = jm.at("status").get<std::string>();
      m.model_s = jm.at("model_s").get<double>();
      m.n_corr = jm.at("n_corr").get<int>();
      m.n_coarse = jm.at("n_coarse").get<int>();
      m.coarse_precision = jm.value("coarse_precision", -1.0);  // absent in records before session 4
      m.coarse_precision_top = jm.value("coarse_precision_top", -1.0);
      m.digest = jm.at("digest").get<std::string>();
      m.hypothesis = jm.value("hypothesis", -1);  // only with a rotation search
      m.hypothesis_inliers = jm.value("hypothesis_inliers", std::vector<int>{});
      if (jm.contains("hypothesis_T"))
        for (const auto& jt : jm.at("hypothesis_T")) m.hypothesis_T.push_back(matrix_of(jt));
      for (const auto& jc : jm.at("cells")) {
        EvalCell c;
        c.samples = jc.at("samples").get<int>();
        c.n = jc.at("n").get<int>();
        c.inlier_ratio = jc.at("inlier_ratio").get<double>();
        for (const auto& je : jc.at("estimates")) {
          EvalEstimate e;
          const std::string name = je.at("estimator").get<std::string>();
          COTREG_CHECK(estimator_parse(name, &e.estimator), "unknown estimator '" << name << "'");
          e.ok = je.at("ok").get<bool>();
          e.status = je.at("status").get<std::string>();
          e.T = matrix_of(je.at("T"));
          e.pose_s = je.at("pose_s").get<double>();
          e.rre_deg = je.at("rre_deg").get<double>();
          e.rte_m = je.at("rte_m").get<double>();
          e.rmse_m = je.at("rmse_m").get<double>();
          e.error2 = je.at("error2").get<double>();
          e.success = je.at("success").get<bool>();
          c.estimates.push_back(e);
        }
        m.cells.push_back(std::move(c));
      }
      r.methods.push_back(std::move(m));
    }
  } catch (const nlohmann::json::exception& ex) {
    throw Error(std::string("malformed eval record: ") + ex.what());
  }
  return r;
}

// ---------------------------------------------------------------- the run

nlohmann::json eval_table_config(const std::string& dataset, const std::string& model_path,
                                 const EvalTableOptions& o) {
  std::string model_digest;
  if (!model_path.empty()) model_digest = nn::fnv1a64_hex(io_read_file(model_path));
  std::vector<std::string> matchers, estimators;
  for (Matcher m : o.matchers) matchers.push_back(matcher_name(m));
  for (Estimator e : o.estimators) estimators.push_back(estimator_name(e));
  const RansacOptions& r = o.ransac;
  const RegisterOptions& f = o.fpfh_options;
  nlohmann::json j = {{"dataset", dataset},
          {"model", model_path},
          {"model_fnv1a", model_digest},
          {"samples", o.samples},
          {"matchers", model_path.empty() ? std::vector<std::string>{} : matchers},
          {"fpfh", o.fpfh},
          {"estimators", estimators},
          {"ransac",
           {{"distance", r.max_correspondence_distance},
            {"max_iterations", r.max_iterations},
            {"confidence", r.confidence},
            {"seed", r.seed},
            {"ransac_n", r.ransac_n},
            {"edge_length_similarity", r.edge_length_similarity},
            {"distance_check", r.distance_check},
            {"refit", r.refit}}},
          {"fpfh_options",
           {{"voxel", f.voxel},
            {"normal_radius_factor", f.normal_radius_factor},
            {"fpfh_radius_factor", f.fpfh_radius_factor},
            {"mutual", f.match.mutual},
            {"top_k", f.match.top_k}}},
          {"thresholds", {o.ir_threshold, o.fmr_threshold, o.rmse_threshold}}};
  // Absent when default, so that runs recorded before these options existed still resume.
  if (o.coarse_radius > 0) j["coarse_radius"] = o.coarse_radius;
  if (std::find(o.estimators.begin(), o.estimators.end(), Estimator::kLgr) != o.estimators.end())
    j["lgr"] = {{"acceptance_radius", o.lgr.acceptance_radius},
                {"min_group", o.lgr.min_group},
                {"refinement_steps", o.lgr.refinement_steps},
                {"local", lgr_local_name(o.lgr.local)},
                {"local_top", o.lgr.local_top}};
  if (o.fine_extraction != FineExtraction::kRowColUnion) j["fine_extraction"] = fine_extraction_name(o.fine_extraction);
  if (o.fine_confidence != FineConfidence::kPatchMax) j["fine_confidence"] = fine_confidence_name(o.fine_confidence);
  if (o.max_coarse > 0) j["max_coarse"] = o.max_coarse;
  if (o.rotation_group != RotationGroup::kNone)
    j["rotation_search"] = {{"group", rotation_group_name(o.rotation_group)},
                            {"selection_samples", o.rotation_selection_samples}};
  if (o.rotation_group == RotationGroup::kPlane) j["rotation_search"]["spin_deg"] = o.rotation_spin_deg;
  return j;
}

std::string eval_find_shipped_model() {
  std::vector<std::string> dirs = {"models"};
#ifdef COTREG_SOURCE_DIR
  dirs.push_back(std::string(COTREG_SOURCE_DIR) + "/models");
#endif
  for (const std::string& dir : dirs) {
    DIR* d = ::opendir(dir.c_str());
    if (!d) continue;
    std::vector<std::string> names;
    while (const dirent* e = ::readdir(d)) {
      const std::string n = e->d_name;
      if (n.rfind("cotreg-", 0) == 0 && n.size() > 4 && n.compare(n.size() - 4, 4, ".bin") == 0)
        names.push_back(n);
    }
    ::closedir(d);
    std::sort(names.begin(), names.end());
    if (!names.empty() && io_is_file(dir + "/" + names.back())) return dir + "/" + names.back();
  }
  return "";
}

namespace {
// Reads the records of an earlier run with the same config; drops a torn last line.
std::map<int, EvalPairRecord> resume_records(const std::string& path,
                                             const nlohmann::json& config) {
  std::map<int, EvalPairRecord> done;
  if (!io_is_file(path)) return done;
  const std::string text = io_read_file(path);
  const auto lines = io_split_lines(text);
  std::vector<std::string> kept;
  for (size_t k = 0; k < lines.size(); ++k) {
    if (lines[k].empty()) continue;
    nlohmann::json j = nlohmann::json::parse(lines[k], nullptr, false);
    if (j.is_discarded()) {
      if (k + 1 == lines.size()) break;  // a line torn by an interruption
      throw Error(path + ":" + std::to_string(k + 1) +
                  ": not JSON (delete the file or pass --fresh)");
    }
    if (kept.empty()) {
      if (!j.contains("config") || j["config"] != config)
        throw Error(path +
                    ": written by a run with another configuration (model, dataset or options); "
                    "pass --fresh or use another --out");
    } else {
      EvalPairRecord r = eval_record_from_json(j);
      done[r.index] = std::move(r);
    }
    kept.emplace_back(lines[k]);
  }
  std::string clean;
  for (const auto& l : kept) clean += l + "\n";
  io_write_file_atomic(path, clean);
  return done;
}

void append_line(const std::string& path, const std::string& line) {
  std::ofstream f(path, std::ios::app | std::ios::binary);
  errno = 0;
  f << line << "\n";
  f.flush();
  // A torn record is dropped by the next resume (resume_records); the cause is in the message.
  if (!f) throw Error(path + ": cannot append a record (" + std::strerror(errno != 0 ? errno : EIO) + ")");
}
}  // namespace

std::vector<EvalPairRecord> eval_table_run(const Dataset& ds, const CotregModel* model,
                                           const EvalTableOptions& opts,
                                           const nlohmann::json& config,
                                           const EvalRunOptions& run) {
  opts.validate();
  COTREG_CHECK(run.limit >= 0, "eval table: limit must be >= 0, got " << run.limit);
  size_t n = ds.pairs.size();
  if (run.limit > 0) n = std::min<size_t>(n, run.limit);
  if (n == 0) throw Error(ds.name + ": the dataset has no pairs");
  std::map<int, EvalPairRecord> done;
  FolderLock lock;  // one run per records file: two would append to it in turn
  if (!run.jsonl.empty()) {
    lock = io_lock_folder(io_parent_dir(run.jsonl), "cotreg eval --table, " + run.jsonl);
    if (!run.fresh) done = resume_records(run.jsonl, config);
    if (done.empty())
      io_write_file_atomic(run.jsonl, nlohmann::json({{"config", config}}).dump() + "\n");
  }
  std::vector<EvalPairRecord> out;
  const double t0 = now_s();
  int computed = 0;
  for (size_t i = 0; i < n; ++i) {
    const PairEntry& e = ds.pairs[i];
    const int index = static_cast<int>(i);
    const auto it = done.find(index);
    // A pair that failed is tried again: the error may have been transient or its input fixed
    // since (the new record, appended, is the one a later resume reads).
    if (it != done.end() && it->second.source == e.source && it->second.target == e.target &&
        it->second.error.empty()) {
      out.push_back(it->second);
      continue;
    }
    if (run.progress) {
      std::string label = e.source.substr(e.source.find_last_of('/') + 1) + " -> " +
                          e.target.substr(e.target.find_last_of('/') + 1);
      if (computed > 0) {
        char eta[64];
        std::snprintf(eta, sizeof eta, "  (%.1f s/pair, ETA %.0f s)", (now_s() - t0) / computed,
                      (now_s() - t0) / computed * static_cast<double>(n - i));
        label += eta;
      }
      run.progress(index, static_cast<int>(n), label);
    }
    EvalPairRecord r;
    const auto found = ds.info.find({e.scene, e.target_id, e.source_id});
    const Eigen::Matrix<double, 6, 6>* info = found == ds.info.end() ? nullptr : &found->second;
    try {
      const LocalCloud src = cloud_read_local(e.source);
      const LocalCloud tgt = cloud_read_local(e.target);
      const EvalPairInference inf = eval_table_infer(model, src.cloud, tgt.cloud, opts);
      r = eval_table_score(e, index, info, src, tgt.origin, inf, opts);
    } catch (const std::exception& ex) {
      r = record_of(e, index, info);  // it still counts, as a failure (eval_table_summarise)
      r.error = ex.what();
    }
    ++computed;
    if (!run.jsonl.empty()) append_line(run.jsonl, eval_record_to_json(r).dump());
    out.push_back(std::move(r));
  }
  if (run.progress) run.progress(static_cast<int>(n), static_cast<int>(n), "done");
  return out;
}

}  // namespace cotreg

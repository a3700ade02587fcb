#include "pipeline/train/trainer.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <numeric>
#include <sstream>

#include "autograd/ops.h"
#include "common/check.h"
#include "common/rng.h"
#include "nn/average.h"
#include "nn/checkpoint.h"
#include "nn/optim.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/pairs.h"
#include "pipeline/io/plot.h"
#include "pipeline/model/config_json.h"
#include "pipeline/model/model_io.h"
#include "pipeline/train/train_plot.h"

namespace cotreg {

namespace fs = std::filesystem;
using nlohmann::json;

// ---------------------------------------------------------------- config

void TrainConfig::validate() const {
  model.validate();
  crop.validate();
  COTREG_CHECK(!datasets.empty() || !pair_lists.empty() || !scans.empty(),
               "train config: no training data (datasets, pair_lists and scans are all empty)");
  COTREG_CHECK(crops_per_scan >= 1, "train config: crops_per_scan must be >= 1, got " << crops_per_scan);
  COTREG_CHECK(epochs >= 1, "train config: epochs must be >= 1, got " << epochs);
  COTREG_CHECK(max_pairs_per_epoch >= 0, "train config: max_pairs_per_epoch must be >= 0");
  COTREG_CHECK(lr > 0 && std::isfinite(lr), "train config: lr must be > 0, got " << lr);
  COTREG_CHECK(lr_decay > 0 && lr_decay <= 1, "train config: lr_decay must be in (0, 1], got " << lr_decay);
  COTREG_CHECK(accumulate >= 1, "train config: accumulate must be >= 1, got " << accumulate);
  COTREG_CHECK(clip_norm >= 0, "train config: clip_norm must be >= 0, got " << clip_norm);
  COTREG_CHECK(weight_decay >= 0, "train config: weight_decay must be >= 0");
  COTREG_CHECK(max_points >= 0, "train config: max_points must be >= 0, got " << max_points);
  COTREG_CHECK(augment_rotation_deg >= 0 && augment_rotation_deg <= 180,
               "train config: augment_rotation_deg must be in [0, 180]");
  COTREG_CHECK(augment_noise >= 0 && std::isfinite(augment_noise), "train config: augment_noise must be >= 0, got " << augment_noise);
  COTREG_CHECK(checkpoint_every >= 0, "train config: checkpoint_every must be >= 0");
  COTREG_CHECK(average_decay == 0 || (average_decay > 0 && average_decay < 1),
               "train config: average_decay must be 0 (off) or in (0, 1), got " << average_decay);
  validation.validate();
  for (const auto& [key, factor] : scales) {
    const auto named = [&](const std::vector<std::string>& v) { return std::find(v.begin(), v.end(), key) != v.end(); };
    COTREG_CHECK(named(datasets) || named(pair_lists) || named(scans),
                 "train config: scales names '" << key << "', which is not an entry of datasets, pair_lists or scans");
    COTREG_CHECK(std::isfinite(factor) && factor > 0,
                 "train config: scales['" << key << "'] must be a finite factor > 0, got " << factor);
  }
  for (const auto& [key, n] : scan_crops) {
    COTREG_CHECK(std::find(scans.begin(), scans.end(), key) != scans.end(),
                 "train config: scan_crops names '" << key << "', which is not an entry of scans");
    COTREG_CHECK(n >= 1, "train config: scan_crops['" << key << "'] must be >= 1, got " << n);
  }
  for (const auto& d : datasets)
    COTREG_CHECK(fs::path(d).filename() != "3dmatch",
                 "train config: '" << d << "' is the 3DMatch validation set; it must not be trained on");
}

TrainConfig train_config_from_json(const json& j, const std::string& what) {
  static const std::vector<std::string> keys = {
      "model", "data_dir", "datasets", "pair_lists", "scans", "crops_per_scan", "crop", "epochs",
      "max_pairs_per_epoch", "lr", "lr_decay", "accumulate", "clip_norm", "weight_decay", "max_points",
      "augment_rotation_deg", "augment_crops", "augment_noise", "checkpoint_every", "seed", "validation", "scales", "scan_crops", "average_decay"};
  json_check_keys(j, keys, what, "");
  TrainConfig c;
  if (j.contains("model")) c.model = cotreg_config_from_json(j.at("model"), what + " (model)");
  json_read(j, "data_dir", c.data_dir, what);
  json_read(j, "datasets", c.datasets, what);
  json_read(j, "pair_lists", c.pair_lists, what);
  json_read(j, "scans", c.scans, what);
  // {"ENTRY": number} objects; integer_only for counts.
  auto read_map = [&](const char* key, auto& out, bool integer_only) {
    if (!j.contains(key)) return;
    const json& m = j.at(key);
    if (!m.is_object()) json_fail(what, std::string(key) + " must be an object {\"ENTRY\": " +
                                            (integer_only ? "COUNT" : "FACTOR") + ", ...}");
    for (const auto& [entry, value] : m.items()) {
      if (integer_only ? !value.is_number_integer() : !value.is_number())
        json_fail(what, std::string(key) + "['" + entry + "'] must be " + (integer_only ? "an integer" : "a number"));
      out[entry] = value.template get<typename std::decay_t<decltype(out)>::mapped_type>();
    }
  };
  read_map("scales", c.scales, false);
  read_map("scan_crops", c.scan_crops, true);
  json_read(j, "crops_per_scan", c.crops_per_scan, what);
  if (j.contains("crop")) {
    const json& k = j.at("crop");
    json_check_keys(k, {"overlap_min", "overlap_max", "split", "noise_sigma", "max_rotation_deg", "max_translation"},
                    what, "crop.");
    json_read(k, "overlap_min", c.crop.overlap_min, what, "crop.");
    json_read(k, "overlap_max", c.crop.overlap_max, what, "crop.");
    json_read(k, "noise_sigma", c.crop.noise_sigma, what, "crop.");
    json_read(k, "max_rotation_deg", c.crop.max_rotation_deg, what, "crop.");
    json_read(k, "max_translation", c.crop.max_translation, what, "crop.");
    std::string split = "any";
    json_read(k, "split", split, what, "crop.");
    if (split == "any") c.crop.split = CropSplit::kAnyDirection;
    else if (split == "horizontal") c.crop.split = CropSplit::kHorizontal;
    else json_fail(what, "crop.split must be \"any\" or \"horizontal\", got \"" + split + "\"");
  }
  json_read(j, "epochs", c.epochs, what);
  json_read(j, "max_pairs_per_epoch", c.max_pairs_per_epoch, what);
  json_read(j, "lr", c.lr, what);
  json_read(j, "lr_decay", c.lr_decay, what);
  json_read(j, "accumulate", c.accumulate, what);
  json_read(j, "clip_norm", c.clip_norm, what);
  json_read(j, "weight_decay", c.weight_decay, what);
  json_read(j, "max_points", c.max_points, what);
  json_read(j, "augment_rotation_deg", c.augment_rotation_deg, what);
  json_read(j, "augment_crops", c.augment_crops, what);
  json_read(j, "augment_noise", c.augment_noise, what);
  json_read(j, "checkpoint_every", c.checkpoint_every, what);
  json_read(j, "average_decay", c.average_decay, what);
  json_read(j, "seed", c.seed, what);
  if (j.contains("validation")) {
    const json& v = j.at("validation");
    json_check_keys(v, {"dataset", "every_epochs", "max_pairs", "samples", "estimator"}, what, "validation.");
    json_read(v, "dataset", c.validation.dataset, what, "validation.");
    json_read(v, "every_epochs", c.validation.every_epochs, what, "validation.");
    json_read(v, "max_pairs", c.validation.max_pairs, what, "validation.");
    json_read(v, "samples", c.validation.reg.num_samples, what, "validation.");
    std::string est = "ransac";
    json_read(v, "estimator", est, what, "validation.");
    if (!estimator_parse(est, &c.validation.reg.estimator))
      json_fail(what, "validation.estimator must be \"ransac\" or \"svd\", got \"" + est + "\"");
  }
  c.crop.voxel = c.model.backbone.pyramid.first_voxel;
  c.crop.overlap_radius = c.model.overlap_radius;
  try {
    c.validate();
  } catch (const Error& e) {
    json_fail(what, e.what());
  }
  return c;
}

json train_config_to_json(const TrainConfig& c) {
  json j = {{"model", cotreg_config_to_json(c.model)},
          {"data_dir", c.data_dir},
          {"datasets", c.datasets},
          {"pair_lists", c.pair_lists},
          {"scans", c.scans},
          {"crops_per_scan", c.crops_per_scan},
          {"crop",
           {{"overlap_min", c.crop.overlap_min},
            {"overlap_max", c.crop.overlap_max},
            {"split", c.crop.split == CropSplit::kHorizontal ? "horizontal" : "any"},
            {"noise_sigma", c.crop.noise_sigma},
            {"max_rotation_deg", c.crop.max_rotation_deg},
            {"max_translation", c.crop.max_translation}}},
          {"epochs", c.epochs},
          {"max_pairs_per_epoch", c.max_pairs_per_epoch},
          {"lr", c.lr},
          {"lr_decay", c.lr_decay},
          {"accumulate", c.accumulate},
          {"clip_norm", c.clip_norm},
          {"weight_decay", c.weight_decay},
          {"max_points", c.max_points},
          {"augment_rotation_deg", c.augment_rotation_deg},
          {"augment_noise", c.augment_noise},
          {"checkpoint_every", c.checkpoint_every},
          {"seed", c.seed}};
  if (!c.scales.empty()) j["scales"] = c.scales;  // only when set: older run configs stay byte-identical
  if (!c.scan_crops.empty()) j["scan_crops"] = c.scan_crops;  // likewise
  if (c.augment_crops) j["augment_crops"] = true;  // only when on: older run configs stay byte-identical
  if (c.average_decay > 0) j["average_decay"] = c.average_decay;  // likewise
  if (c.validation.enabled())  // only when on: configs written before validation existed still resume
    j["validation"] = {{"dataset", c.validation.dataset},
                       {"every_epochs", c.validation.every_epochs},
                       {"max_pairs", c.validation.max_pairs},
                       {"samples", c.validation.reg.num_samples},
                       {"estimator", estimator_name(c.validation.reg.estimator)}};
  return j;
}

TrainConfig train_config_read(const std::string& path) {
  json j;
  try {
    j = json::parse(io_read_file(path));
  } catch (const json::exception& e) {
    throw Error(path + ": not valid JSON (" + e.what() + ")");
  }
  return train_config_from_json(j, path);
}

// ---------------------------------------------------------------- items and samples

std::string TrainItem::name() const {
  if (!label.empty()) return label;
  if (generated) return fs::path(scan).filename().string() + "#crop" + std::to_string(crop_index);
  return fs::path(source).filename().string() + "->" + fs::path(target).filename().string();
}

namespace {
std::string resolve(const TrainConfig& c, const std::string& p) {
  return fs::path(p).is_absolute() ? p : (fs::path(c.data_dir) / p).string();
}

double scale_of(const TrainConfig& c, const std::string& entry) {
  const auto it = c.scales.find(entry);
  return it == c.scales.end() ? 1.0 : it->second;
}

// The 3DMatch validation fragments (../shared/data/3dmatch/fragments, whose pairs are
// 3dmatch/pairs.txt) are never trained on, as a posed pair or as a scan to crop. The test is on
// the canonical path, so "a/../3dmatch/fragments", a doubled slash or a symlinked folder or file
// are caught as well as the plain path. (A copy elsewhere is not: the guard is against mistakes.)
void refuse_validation_fragment(const std::string& path) {
  std::error_code ec;
  const fs::path canonical = fs::weakly_canonical(path, ec);
  const std::string p = (ec ? fs::path(path).lexically_normal() : canonical).generic_string();
  if (p.find("/3dmatch/fragments/") != std::string::npos || p.rfind("3dmatch/fragments/", 0) == 0)
    throw Error(path + ": a 3DMatch validation fragment; it must not be trained on");
}

// The rigid transform nearest to T: R projected onto SO(3) (R = U S V^T -> U diag(1, 1, det) V^T,
// the closest rotation in the Frobenius norm), the translation kept, the last row 0 0 0 1.
Transform nearest_rigid(const Transform& T) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(T.topLeftCorner<3, 3>(),
                                              Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return transform_from_rt(svd.matrixU() * D * svd.matrixV().transpose(), T.topRightCorner<3, 1>());
}

void add_pairs(std::vector<TrainItem>& items, const std::vector<PairEntry>& pairs, const std::string& what,
               const std::string& origin, double scale) {
  for (const PairEntry& e : pairs) {
    if (!e.has_gt) throw Error(what + ": pair " + e.source + " -> " + e.target + " has no ground truth");
    TrainItem it;
    it.source = e.source;
    it.target = e.target;
    // A ground truth the loader accepted (rigid to kGtRigidTolerance, e.g. printed to 3 decimals)
    // but the loss would refuse is trained as its nearest rigid transform; one within the loss's
    // tolerance is kept bit for bit (every recorded run trained on such ground truth as given).
    it.T = transform_rigid_deviation(e.T) > kLossRigidTolerance ? nearest_rigid(e.T) : e.T;
    it.scale = scale;
    it.origin = origin;
    items.push_back(it);
  }
}
}  // namespace

namespace {
// `path` relative to data_dir when inside it, else whole (both lexically normalised).
std::string data_relative(const TrainConfig& c, const std::string& path) {
  const fs::path p = fs::path(path).lexically_normal();
  const fs::path r = p.lexically_relative(fs::path(c.data_dir).lexically_normal());
  return r.empty() || *r.begin() == ".." ? p.generic_string() : r.generic_string();
}

// Items whose name() (file names only) another item shares get their paths relative to data_dir
// as their label, and one that still collides (the same pair listed twice) " #2", " #3", ... from
// its second occurrence on: the name seeds the item's draws (item_seed) and is the log's pair, so
// colliding items drew the same augmentation every epoch. An item whose file name is unique keeps
// it, and its draws: runs without collisions are unchanged.
void name_colliding_items(const TrainConfig& c, std::vector<TrainItem>& items) {
  std::map<std::string, int> count;
  for (const TrainItem& it : items) ++count[it.name()];
  std::map<std::string, int> seen;
  for (TrainItem& it : items) {
    if (count.at(it.name()) < 2) continue;
    std::string label = it.generated
                            ? data_relative(c, it.scan) + "#crop" + std::to_string(it.crop_index)
                            : data_relative(c, it.source) + "->" + data_relative(c, it.target);
    const int n = ++seen[label];
    if (n > 1) label += " #" + std::to_string(n);
    it.label = label;
  }
}
}  // namespace

std::vector<TrainItem> train_items(const TrainConfig& c) {
  c.validate();
  std::vector<TrainItem> items;
  // An entry that gives no pair is an error: a run of such entries alone has nothing to train,
  // and one beside others was most likely meant to hold pairs.
  for (const auto& d : c.datasets) {
    const std::string dir = resolve(c, d);
    const std::vector<PairEntry> pairs = pairs_convert_dataset(dir);
    if (pairs.empty()) throw Error(dir + ": no training items (the dataset lists no pairs)");
    add_pairs(items, pairs, dir, d, scale_of(c, d));
  }
  for (const auto& l : c.pair_lists) {
    const std::string path = resolve(c, l);
    const std::vector<PairEntry> pairs = pair_list_read(path);
    if (pairs.empty()) throw Error(path + ": no training items (the pair list holds no pairs)");
    add_pairs(items, pairs, path, l, scale_of(c, l));
  }
  for (const auto& s : c.scans) {
    const std::string path = resolve(c, s);
    if (!io_is_file(path)) throw Error(path + ": scan not found");
    refuse_validation_fragment(path);  // a crop of a validation fragment is validation data too
    const auto n = c.scan_crops.find(s);
    for (int k = 0; k < (n == c.scan_crops.end() ? c.crops_per_scan : n->second); ++k) {
      TrainItem it;
      it.generated = true;
      it.scan = path;
      it.crop_index = k;
      it.scale = scale_of(c, s);
      it.origin = s;
      items.push_back(it);
    }
  }
  for (const TrainItem& it : items) {
    if (it.generated) continue;  // its scan was checked above, once
    for (const std::string& p : {it.source, it.target}) {
      if (!io_is_file(p)) throw Error(p + ": cloud not found");
      refuse_validation_fragment(p);
    }
  }
  name_colliding_items(c, items);
  return items;
}

std::string train_items_summary(const TrainConfig& c, const std::vector<TrainItem>& items) {
  std::vector<std::string> order;  // entries in first-seen (= config) order
  std::map<std::string, std::pair<int64_t, const TrainItem*>> count;
  for (const TrainItem& it : items) {
    auto [pos, fresh] = count.try_emplace(it.origin, 0, &it);
    if (fresh) order.push_back(it.origin);
    ++pos->second.first;
  }
  std::ostringstream out;
  out << "training items: " << items.size();
  if (c.max_pairs_per_epoch > 0 && c.max_pairs_per_epoch < static_cast<int>(items.size()))
    out << " (a seeded " << c.max_pairs_per_epoch << " of them per epoch)";
  out << "\n";
  for (const std::string& o : order) {
    const auto& [n, first] = count.at(o);
    out << "  " << o << ": " << n << (first->generated ? " crops per epoch" : n == 1 ? " posed pair" : " posed pairs");
    if (first->scale != 1) out << ", scale " << first->scale;
    out << "\n";
  }
  return out.str();
}

namespace {
// The cloud at `path` about its own origin (cloud_read_local: re-centred when far from the
// file's origin, the origin in the file's units) with its points multiplied by `scale` (normals
// unchanged), read once.
const LocalCloud& cached_cloud(const std::string& path, double scale) {
  static std::mutex mu;
  static std::map<std::pair<std::string, double>, LocalCloud> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache.find({path, scale});
  if (it == cache.end()) {
    LocalCloud cloud = cloud_read_local(path);
    if (scale != 1) cloud.cloud.points *= static_cast<float>(scale);
    it = cache.emplace(std::make_pair(path, scale), std::move(cloud)).first;
  }
  return it->second;
}

PointsF voxelise(const PointCloud& cloud, double voxel) {
  VoxelOptions vo;
  vo.voxel_size = voxel;
  vo.mode = VoxelMode::kBarycentre;
  return voxel_subsample(cloud, vo).cloud.points;
}

// At most `cap` rows, a seeded subset kept in input order.
PointsF cap_points(const PointsF& p, int cap, Rng& rng) {
  if (cap <= 0 || p.rows() <= cap) return p;
  std::vector<int32_t> idx(p.rows());
  std::iota(idx.begin(), idx.end(), 0);
  for (int k = 0; k < cap; ++k) std::swap(idx[k], idx[k + rng.below(idx.size() - k)]);
  idx.resize(cap);
  std::sort(idx.begin(), idx.end());
  PointsF out(cap, 3);
  for (int k = 0; k < cap; ++k) out.row(k) = p.row(idx[k]);
  return out;
}

void add_noise(PointsF& p, double sigma, Rng& rng) {
  if (sigma <= 0) return;
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    for (int k = 0; k < 3; ++k) p(i, k) += static_cast<float>(std::clamp(rng.normal(), -3.0, 3.0) * sigma);
}

// A crop pair of the scan from `seed`; a draw with a crop below min_points (a small scan, an
// unlucky direction or overlap) is drawn again from rng_stream_seed(seed, k), k = 1, 2, ...: the
// same draws every time, so a resumed run redraws exactly what the uninterrupted one did, and the
// first draw is the one crop_pair_make(seed) gives (runs without a small crop are unchanged).
// After kCropDraws draws the scan is named: it is too small for the voxel.
constexpr int kCropDraws = 10;
CropPair crop_with_redraws(const PointCloud& scan, const CropPairOptions& o, uint64_t seed,
                           const std::string& what) {
  CropPair p;
  for (int k = 0; k < kCropDraws; ++k)
    if (crop_pair_try_make(scan, o, k == 0 ? seed : rng_stream_seed(seed, static_cast<uint64_t>(k)),
                           what, &p))
      return p;
  std::ostringstream msg;
  msg << what << ": " << kCropDraws << " crop pairs drawn were all too small (the last "
      << p.source.size() << " and " << p.target.size() << " points, need " << o.min_points
      << "); the scan is too small for the voxel " << o.voxel
      << " m: lower the voxel, use a denser scan or leave it out";
  throw Error(msg.str());
}

uint64_t item_seed(const TrainConfig& c, const TrainItem& item, int64_t epoch) {
  const uint64_t h = rng_name_hash(item.name());  // stable across list orders
  return rng_stream_seed(rng_stream_seed(c.seed, static_cast<uint64_t>(epoch)), h);
}
}  // namespace

TrainSchedule train_schedule(const TrainConfig& c, int64_t n_items) {
  COTREG_CHECK(n_items > 0, "train: no training items");
  TrainSchedule s;
  s.per_epoch =
      c.max_pairs_per_epoch > 0 ? std::min<int64_t>(c.max_pairs_per_epoch, n_items) : n_items;
  COTREG_CHECK(c.accumulate <= s.per_epoch,
               "train config: accumulate "
                   << c.accumulate << " is more than the " << s.per_epoch
                   << " training items drawn per epoch"
                   << (s.per_epoch < n_items ? " (max_pairs_per_epoch)" : "")
                   << ": a step would repeat items with uneven weights; set accumulate to at most "
                   << s.per_epoch);
  // The last per_epoch % accumulate items of an epoch's order are left out.
  s.steps_per_epoch = s.per_epoch / c.accumulate;
  s.total_steps = s.steps_per_epoch * c.epochs;
  return s;
}

std::vector<int64_t> train_epoch_order(const TrainConfig& c, int64_t n_items, int64_t epoch, int64_t per_epoch) {
  COTREG_CHECK(n_items >= 0 && per_epoch >= 0 && per_epoch <= n_items,
               "train_epoch_order: " << per_epoch << " of " << n_items << " items");
  std::vector<int64_t> order(n_items);
  std::iota(order.begin(), order.end(), 0);
  Rng rng(rng_stream_seed(c.seed ^ 0x5eedULL, static_cast<uint64_t>(epoch)));
  for (int64_t k = n_items - 1; k > 0; --k) std::swap(order[k], order[rng.below(static_cast<uint64_t>(k + 1))]);
  order.resize(per_epoch);
  return order;
}

TrainSample train_sample_make(const TrainConfig& c, const TrainItem& item, int64_t epoch) {
  const double voxel = c.model.backbone.pyramid.first_voxel;
  Rng rng(item_seed(c, item, epoch));
  TrainSample s;
  s.name = item.name();
  // Rotate the source about its centroid: src' = A src, so T' = T A^-1.
  auto rotate_source = [&] {
    const Eigen::Vector3d centroid = s.source.cast<double>().colwise().mean().transpose();
    const Transform R = random_rigid_transform(rng, c.augment_rotation_deg, 0.0);
    Transform A = Transform::Identity();
    A.topLeftCorner<3, 3>() = R.topLeftCorner<3, 3>();
    A.topRightCorner<3, 1>() = centroid - R.topLeftCorner<3, 3>() * centroid;
    s.source = transform_points(A, s.source);
    s.T = transform_compose(s.T, transform_inverse(A));
  };
  if (item.generated) {
    CropPairOptions o = c.crop;
    o.voxel = voxel;
    o.measure_overlap = false;  // never read here; the pair is the same without it
    const CropPair p =
        crop_with_redraws(cached_cloud(item.scan, item.scale).cloud, o, rng.next_u64(), item.scan);
    s.source = cap_points(p.source.points, c.max_points, rng);
    s.target = cap_points(p.target.points, c.max_points, rng);
    s.T = p.T_gt;
    if (c.augment_crops && c.augment_rotation_deg > 0) rotate_source();  // the crop has its own noise
    return s;
  }
  // The reader names its file itself; a cloud it accepts can still lie beyond the voxel grid.
  const LocalCloud& src = cached_cloud(item.source, item.scale);
  const LocalCloud& tgt = cached_cloud(item.target, item.scale);
  s.source = cap_points(with_context(item.source, [&] { return voxelise(src.cloud, voxel); }),
                        c.max_points, rng);
  s.target = cap_points(with_context(item.target, [&] { return voxelise(tgt.cloud, voxel); }),
                        c.max_points, rng);
  s.T = transform_to_local(item.T, src.origin, tgt.origin);  // the pose between the local clouds
  // p_t = R p_s + t, so s p_t = R (s p_s) + s t
  for (int r = 0; r < 3; ++r) s.T(r, 3) *= item.scale;
  if (c.augment_rotation_deg > 0) rotate_source();
  add_noise(s.source, c.augment_noise, rng);
  add_noise(s.target, c.augment_noise, rng);
  return s;
}

// ---------------------------------------------------------------- the loop

PlotSpec validation_plot_spec(const std::vector<TrainValidationLog>& all) {
  PlotSpec s;
  s.title = "Validation during training";
  s.xlabel = "optimiser step";
  s.ylabel = "fraction";
  s.y_min = 0;
  s.y_max = 1;
  PlotSeries ir{"mean IR@10cm", {}, {}}, fmr{"FMR", {}, {}}, rmse{"success (RMSE < 0.2 m)", {}, {}},
      rr{"official RR", {}, {}};
  for (const TrainValidationLog& v : all) {
    const double x = static_cast<double>(v.step);
    ir.x.push_back(x), ir.y.push_back(v.result.mean_ir);
    fmr.x.push_back(x), fmr.y.push_back(v.result.fmr);
    // Over every pair, an errored one a failure: the denominator of the IR and FMR.
    const int n = std::max(1, v.result.evaluated + v.result.errors);
    rmse.x.push_back(x), rmse.y.push_back(static_cast<double>(v.result.success_rmse) / n);
    if (v.result.rr_official >= 0) rr.x.push_back(x), rr.y.push_back(v.result.rr_official);
  }
  s.series = {ir, fmr, rmse};
  if (!rr.x.empty()) s.series.push_back(rr);
  return s;
}

namespace {
const char* kCsvHeader = "step,epoch,lr,total,coarse_circle,coarse_bce,fine_circle,fine_bce,grad_norm,seconds,pair";

std::string csv_line(const TrainStepLog& l) {
  char buf[512];  // the numbers; the pair is appended whole (labels of colliding names are long)
  std::snprintf(buf, sizeof(buf), "%lld,%lld,%.6g,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.3f,",
                static_cast<long long>(l.step), static_cast<long long>(l.epoch), l.lr, l.loss.total,
                l.loss.coarse_circle, l.loss.coarse_bce, l.loss.fine_circle, l.loss.fine_bce,
                l.grad_norm, l.seconds);
  return buf + l.pair;
}

// Lines of an existing log with step < `before` (a resumed run rewrites the rest).
std::vector<std::string> csv_keep(const std::string& path, int64_t before) {
  std::vector<std::string> kept;
  if (!io_is_file(path)) return kept;
  const std::string text = io_read_file(path);
  bool header = true;
  for (std::string_view line : io_split_lines(text)) {
    if (header) {
      header = false;
      continue;
    }
    if (line.empty()) continue;
    long long step = -1;
    if (io_parse_int64(line.substr(0, line.find(',')), &step) && step < before) kept.emplace_back(line);
  }
  return kept;
}

const char* kValidationHeader = "step,epoch,pairs,errors,mean_ir,fmr,success_rmse,rr_official,rr_succeeded,rr_counted,seconds";

std::string validation_line(const TrainValidationLog& v) {
  const ValidationResult& r = v.result;
  char buf[512];
  std::snprintf(buf, sizeof(buf), "%lld,%lld,%d,%d,%.6f,%.6f,%d,%.6f,%d,%d,%.3f", static_cast<long long>(v.step),
                static_cast<long long>(v.epoch), r.evaluated, r.errors, r.mean_ir, r.fmr, r.success_rmse, r.rr_official,
                r.rr_succeeded, r.rr_counted, r.seconds);
  return buf;
}

// The kept rows of validation.csv (for the plot), parsed back.
std::vector<TrainValidationLog> validation_rows(const std::vector<std::string>& lines) {
  std::vector<TrainValidationLog> out;
  for (const std::string& line : lines) {
    TrainValidationLog v;
    long long step = 0, epoch = 0;
    ValidationResult& r = v.result;
    if (std::sscanf(line.c_str(), "%lld,%lld,%d,%d,%lf,%lf,%d,%lf,%d,%d,%lf", &step, &epoch, &r.evaluated, &r.errors, &r.mean_ir,
                    &r.fmr, &r.success_rmse, &r.rr_official, &r.rr_succeeded, &r.rr_counted, &r.seconds) == 11) {
      v.step = step;
      v.epoch = epoch;
      out.push_back(v);
    }
  }
  return out;
}

// The config that must match for --resume. Left out: the validation settings and
// checkpoint_every, which do not change training (validation draws no training randomness; every
// step is computed from (seed, step), so when checkpoints are written only decides where a run
// can resume: Trainer.ResumeNamesTheDifferingKeyAndAllowsAnotherCheckpointEvery). data_dir is
// compared lexically normalised, so "data/" and "data" are the same folder.
json training_identity(const std::string& config_text, const std::string& what) {
  json j;
  try {
    j = json::parse(config_text);
  } catch (const json::exception& e) {
    throw Error(what + ": the stored training config is not valid JSON (" + e.what() + ")");
  }
  j.erase("validation");
  j.erase("checkpoint_every");
  j.erase("training_items");  // compared on its own (train_run)
  if (j.contains("data_dir") && j.at("data_dir").is_string()) {
    std::string d =
        fs::path(j.at("data_dir").get<std::string>()).lexically_normal().generic_string();
    while (d.size() > 1 && d.back() == '/') d.pop_back();
    j["data_dir"] = d;
  }
  return j;
}

// What the run trains on, beyond its config: the items' count and a digest of each item's kind,
// files (lexically normalised), crop index, scale, ground truth and entry, in order. Stored in the
// checkpoint's copy of the config ("training_items"), so a resume notices an edited pair list or
// dataset, which the config's text does not show.
json training_items_identity(const std::vector<TrainItem>& items) {
  std::string text;
  char buf[64];
  const auto path = [](const std::string& p) {
    return fs::path(p).lexically_normal().generic_string();
  };
  for (const TrainItem& it : items) {
    text += it.generated ? "crop\t" + path(it.scan) + "\t" + std::to_string(it.crop_index)
                         : "pair\t" + path(it.source) + "\t" + path(it.target);
    for (int k = 0; k < 16 && !it.generated; ++k) {
      std::snprintf(buf, sizeof buf, "\t%.17g", it.T(k / 4, k % 4));
      text += buf;
    }
    std::snprintf(buf, sizeof buf, "\t%.17g\t", it.scale);
    text += buf + it.origin + "\n";
  }
  return {{"count", items.size()}, {"fnv1a", nn::fnv1a64_hex(text)}};
}

// The keys in which `stored` (the checkpoint's) and `now` differ, nested ones as a.b, at most
// `limit`: "lr (0.0005 in the checkpoint, 0.002 now)".
void json_differences(const json& stored, const json& now, const std::string& prefix, size_t limit,
                      std::vector<std::string>* out) {
  const auto shown = [](const json* v) {
    if (!v) return std::string("absent");
    std::string t = v->dump();
    return t.size() > 60 ? t.substr(0, 57) + "..." : t;
  };
  if (!stored.is_object() || !now.is_object()) {
    if (stored != now)
      out->push_back((prefix.empty() ? "the config" : prefix) + " (" + shown(&stored) +
                     " in the checkpoint, " + shown(&now) + " now)");
    return;
  }
  std::vector<std::string> keys;
  for (const auto& [k, v] : stored.items()) keys.push_back(k);
  for (const auto& [k, v] : now.items())
    if (!stored.contains(k)) keys.push_back(k);
  std::sort(keys.begin(), keys.end());
  for (const std::string& k : keys) {
    if (out->size() >= limit) return;
    const json* a = stored.contains(k) ? &stored.at(k) : nullptr;
    const json* b = now.contains(k) ? &now.at(k) : nullptr;
    const std::string name = prefix.empty() ? k : prefix + "." + k;
    if (a && b)
      json_differences(*a, *b, name, limit, out);
    else
      out->push_back(name + " (" + shown(a) + " in the checkpoint, " + shown(b) + " now)");
  }
}

void validation_plot(const std::vector<TrainValidationLog>& all, const std::string& png) {
  plot_write_png(validation_plot_spec(all), png);
}

double grad_norm_of(const nn::NamedParams& p) {
  double s = 0;
  for (const ag::Tensor& t : p.tensors) {
    if (!t.has_grad()) continue;
    const float* g = t.grad_data();
    for (int64_t k = 0; k < t.numel(); ++k) s += static_cast<double>(g[k]) * g[k];
  }
  return std::sqrt(s);
}

std::string fmt_seconds(double s) {
  char buf[64];
  if (s < 120) std::snprintf(buf, sizeof(buf), "%.0fs", s);
  else if (s < 7200) std::snprintf(buf, sizeof(buf), "%.1fm", s / 60);
  else std::snprintf(buf, sizeof(buf), "%.1fh", s / 3600);
  return buf;
}
}  // namespace

TrainOutputFiles train_output_files(const std::string& out_dir) {
  const auto in = [&](const char* name) { return (fs::path(out_dir) / name).string(); };
  TrainOutputFiles f;
  f.config = in("config.json");
  f.checkpoint = in("checkpoint.bin");
  f.model = in("model.bin");
  f.model_last = in("model_last.bin");
  f.log = in("train_log.csv");
  f.curves = in("train_curves.png");
  f.validation_csv = in("validation.csv");
  f.validation_png = in("validation.png");
  return f;
}

std::vector<std::string> TrainOutputFiles::all() const {
  return {config, checkpoint, model, model_last, log, curves, validation_csv, validation_png};
}

TrainResult train_run(const TrainConfig& c, const TrainRunOptions& opts) {
  c.validate();
  COTREG_CHECK(!opts.out_dir.empty(), "train: an output folder is required");
  fs::create_directories(opts.out_dir);
  const FolderLock lock = io_lock_folder(opts.out_dir, "cotreg train into " + opts.out_dir);  // one run per folder
  const TrainOutputFiles out = train_output_files(opts.out_dir);
  const std::string& ckpt_path = out.checkpoint;
  const std::string& model_path = out.model;
  const std::string& csv_path = out.log;
  const std::string& val_path = out.validation_csv;
  const std::string& val_png = out.validation_png;
  const std::string& curves_path = out.curves;
  ValidationOptions vopts = c.validation;
  if (vopts.enabled() && !fs::path(vopts.dataset).is_absolute())
    vopts.dataset = (fs::path(c.data_dir) / vopts.dataset).string();
  const std::string config_text = train_config_to_json(c).dump(2);

  if (vopts.enabled()) validation_dataset_open(vopts);  // a wrong validation set stops the run now
  const std::vector<TrainItem> items = train_items(c);
  if (opts.progress) std::fprintf(stderr, "%s", train_items_summary(c, items).c_str());
  const int64_t n_items = static_cast<int64_t>(items.size());
  // Refuses a run without items and accumulate > per_epoch before any work.
  const TrainSchedule schedule = train_schedule(c, n_items);
  const int64_t per_epoch = schedule.per_epoch;
  const int64_t steps_per_epoch = schedule.steps_per_epoch;
  const int64_t total_steps = schedule.total_steps;
  const int64_t stop = opts.max_steps >= 0 ? std::min(opts.max_steps, total_steps) : total_steps;

  // The checkpoint's copy of the config also records the items (config.json stays the config).
  const json items_now = training_items_identity(items);
  json ckpt_config = train_config_to_json(c);
  ckpt_config["training_items"] = items_now;
  const std::string ckpt_config_text = ckpt_config.dump(2);

  CotregModel model = cotreg_model_make(c.model);
  nn::NamedParams params = cotreg_model_parameters(model);
  nn::NamedParams state = cotreg_model_state(model);
  nn::AdamOptions ao;
  ao.lr = c.lr;
  ao.weight_decay = c.weight_decay;
  nn::Optimizer opt = nn::adam_create(params, ao);
  const bool averaging = c.average_decay > 0;
  nn::ParamAverage average;
  if (averaging) average = nn::param_average_create(params, c.average_decay);

  COTREG_CHECK(!(opts.resume && opts.fresh), "train: --resume and --fresh exclude each other");
  COTREG_CHECK(opts.resume || opts.fresh || !fs::exists(ckpt_path),
               ckpt_path << " exists (an earlier run in " << opts.out_dir
                         << "): pass --resume to continue it, --fresh to start over and replace it, or another --out");
  int64_t start = 0;
  if (opts.resume) {
    const nn::Checkpoint ck = nn::checkpoint_load(ckpt_path);
    const json stored = training_identity(ck.config, ckpt_path),
               now = training_identity(config_text, "the training config");
    if (stored != now) {
      std::vector<std::string> diff;
      json_differences(stored, now, "", 3, &diff);
      std::string list;
      for (const std::string& d : diff) list += (list.empty() ? "" : "; ") + d;
      throw Error(ckpt_path + ": written with a different training config (" + list +
                  "); refusing to resume (see " + out.config + ")");
    }
    // The same config over other items (a pair list or dataset edited since) would silently remap
    // the steps onto other epochs, items and learning rates.
    const json stored_items = json::parse(ck.config).value("training_items", json());
    if (!stored_items.is_null() && stored_items != items_now)
      throw Error(ckpt_path + ": trained on other training items (" +
                  stored_items.value("count", json()).dump() + " items, digest " +
                  stored_items.value("fnv1a", json()).dump() + "; the config now gives " +
                  items_now.at("count").dump() + ", digest " + items_now.at("fnv1a").dump() +
                  "): a dataset, pair list or scan changed since; refusing to resume");
    // A checkpoint written before the items were recorded: its epoch must still be its step's.
    if (ck.epoch != ck.step / steps_per_epoch)
      throw Error(ckpt_path + ": holds step " + std::to_string(ck.step) + " of epoch " +
                  std::to_string(ck.epoch) + ", but with the config's " +
                  std::to_string(steps_per_epoch) + " steps per epoch that step is in epoch " +
                  std::to_string(ck.step / steps_per_epoch) +
                  ": the training items changed since; refusing to resume");
    nn::checkpoint_restore(ck, state, &opt);
    if (averaging) nn::checkpoint_restore_average(ck, average);
    start = ck.step;
  }
  const auto wrote = [&](const std::string& path) {
    if (opts.after_write) opts.after_write(path);
  };
  // A run that does not resume replaces the folder's run whole: no file of it (an older
  // validation.csv or plot, another run's model_last.bin) stays beside this run's.
  if (!opts.resume)
    for (const std::string& f : out.all()) fs::remove(f);
  const std::string& config_path = out.config;
  io_write_file_atomic(config_path, config_text + "\n");
  wrote(config_path);
  std::vector<std::string> csv = csv_keep(csv_path, start);
  // Validation rows after step `start` are recomputed by this run.
  std::vector<std::string> val_csv = csv_keep(val_path, start + 1);
  std::vector<TrainValidationLog> val_all = validation_rows(val_csv);

  // The log goes first, the checkpoint last: a run killed between the two writes leaves log rows
  // beyond the checkpoint, which the resumed run drops and recomputes (csv_keep). The other order
  // would leave a checkpoint ahead of its log, and the rows in between would never be written.
  int64_t saved_step = opts.resume ? start : -1;  // the step checkpoint.bin now holds (-1: none of this run)
  auto save = [&](int64_t step_done) {
    std::string text = std::string(kCsvHeader) + "\n";
    for (const auto& l : csv) text += l + "\n";
    io_write_file_atomic(csv_path, text);
    wrote(csv_path);
    if (!csv.empty()) {
      train_log_plot(csv_path, curves_path);  // the loss curves so far
      wrote(curves_path);
    }
    const int64_t epoch = step_done / steps_per_epoch;
    nn::Checkpoint ck = nn::checkpoint_capture(state, &opt, step_done, epoch, ckpt_config_text, "");
    if (averaging) nn::checkpoint_capture_average(ck, average);
    nn::checkpoint_save(ckpt_path, ck);
    saved_step = step_done;
    wrote(ckpt_path);
  };
  // Validation after `done` steps (the weights of now, averaged if averaging): a row of
  // validation.csv and the plot of every row.
  TrainResult res;
  const auto validate = [&](int64_t done) {
    if (opts.progress) std::fprintf(stderr, "\n");
    TrainValidationLog v;
    v.step = done;
    v.epoch = done / steps_per_epoch;
    if (averaging) nn::param_average_swap(average);  // score the averaged weights (model.bin's)
    v.result = train_validate(model, vopts);
    if (averaging) nn::param_average_swap(average);
    val_csv.push_back(validation_line(v));
    val_all.push_back(v);
    std::string text = std::string(kValidationHeader) + "\n";
    for (const auto& l : val_csv) text += l + "\n";
    io_write_file_atomic(val_path, text);
    wrote(val_path);
    if (opts.progress) {
      std::fprintf(stderr, "[validation after step %lld] %d pairs: IR %.3f FMR %.3f, %d with RMSE < 0.2 m", static_cast<long long>(done),
                   v.result.evaluated, v.result.mean_ir, v.result.fmr, v.result.success_rmse);
      if (v.result.rr_official >= 0)
        std::fprintf(stderr, ", RR %.3f (%d/%d)", v.result.rr_official, v.result.rr_succeeded, v.result.rr_counted);
      std::fprintf(stderr, " (%.1f s)\n", v.result.seconds);
    }
    validation_plot(val_all, val_png);
    wrote(val_png);
    res.validation.push_back(std::move(v));
  };
  const auto validation_point = [&](int64_t done) {
    return vopts.enabled() && done > 0 &&
           ((done % steps_per_epoch == 0 && (done / steps_per_epoch) % vopts.every_epochs == 0) || done == stop);
  };
  // A run killed after its checkpoint but before that step's validation row: validate now, with
  // the checkpoint's weights, as the uninterrupted run did (validation reads no training randomness).
  // A run killed between validation.csv and its plot: the plot of the kept rows, drawn again.
  if (opts.resume && validation_point(start) &&
      std::none_of(val_all.begin(), val_all.end(), [&](const TrainValidationLog& v) { return v.step == start; })) {
    validate(start);
  } else if (opts.resume && vopts.enabled() && !val_all.empty()) {
    validation_plot(val_all, val_png);
    wrote(val_png);
  }

  const auto t_start = std::chrono::steady_clock::now();
  std::vector<int64_t> order;
  int64_t order_epoch = -1;
  for (int64_t s = start; s < stop; ++s) {
    const auto t0 = std::chrono::steady_clock::now();
    const int64_t epoch = s / steps_per_epoch;
    if (epoch != order_epoch) {
      order = train_epoch_order(c, n_items, epoch, per_epoch);
      order_epoch = epoch;
    }
    const double lr = nn::exponential_lr(c.lr, c.lr_decay, epoch);
    TrainStepLog log;
    log.step = s;
    log.epoch = epoch;
    log.lr = lr;
    const int64_t within = s % steps_per_epoch;
    // Any error of the step (a diverging run usually fails first in a loss's own finiteness
    // check) names the step and what checkpoint.bin holds; errors of one item name its pair.
    const std::string step_context =
        "train: step " + std::to_string(s) +
        (saved_step < 0 ? std::string(" (no checkpoint written by this run yet)")
                        : " (" + ckpt_path + " holds step " + std::to_string(saved_step) + ")");
    with_context(step_context, [&] {
      for (int a = 0; a < c.accumulate; ++a) {
        // within * accumulate + a < steps_per_epoch * accumulate <= per_epoch (train_schedule)
        const TrainItem& item = items[order[within * c.accumulate + a]];
        const TrainSample sample = train_sample_make(c, item, epoch);  // names the scan / pair itself
        ag::Tape tape;
        const CotregForward f = cotreg_forward(tape, model, sample.source, sample.target, sample.name);
        CotregLossParts parts;
        ag::Tensor loss = with_context(sample.name, [&] {
          ag::Tensor l = cotreg_loss(tape, model, f, sample.T,
                                     rng_stream_seed(c.seed ^ 0x1055ULL, static_cast<uint64_t>(s * c.accumulate + a)), &parts);
          if (!std::isfinite(parts.total)) throw Error("non-finite loss " + std::to_string(parts.total));
          return l;
        });
        ag::backward(tape, loss);
        const double w = 1.0 / c.accumulate;
        log.loss.total += w * parts.total;
        log.loss.coarse_circle += w * parts.coarse_circle;
        log.loss.coarse_bce += w * parts.coarse_bce;
        log.loss.fine_circle += w * parts.fine_circle;
        log.loss.fine_bce += w * parts.fine_bce;
        log.pair += (a ? "+" : "") + sample.name;
      }
      if (c.accumulate > 1) nn::scale_grads(params, 1.0f / static_cast<float>(c.accumulate));
      log.grad_norm = c.clip_norm > 0 ? nn::clip_grad_norm(params, c.clip_norm) : grad_norm_of(params);
      if (!std::isfinite(log.grad_norm)) throw Error(log.pair + ": non-finite gradient norm");
    });
    nn::optimizer_step(opt, lr);
    nn::optimizer_zero_grad(opt);
    if (averaging) nn::param_average_update(average);
    log.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    csv.push_back(csv_line(log));
    res.log.push_back(log);

    const int64_t done = s + 1;
    const bool epoch_end = done % steps_per_epoch == 0;
    if (epoch_end || done == stop || (c.checkpoint_every > 0 && done % c.checkpoint_every == 0)) save(done);
    if (validation_point(done)) validate(done);
    if (opts.progress) {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
      const double per = elapsed / static_cast<double>(done - start);
      std::fprintf(stderr, "\r[step %lld/%lld] epoch %lld lr %.2e loss %.4f (C %.3f CO %.3f F %.3f FO %.3f) %.2f s/step ETA %s   ",
                   static_cast<long long>(done), static_cast<long long>(stop), static_cast<long long>(epoch), lr,
                   log.loss.total, log.loss.coarse_circle, log.loss.coarse_bce, log.loss.fine_circle, log.loss.fine_bce,
                   per, fmt_seconds(per * static_cast<double>(stop - done)).c_str());
      if (done == stop || epoch_end) std::fprintf(stderr, "\n");
    }
  }
  if (start >= stop) save(start);
  if (averaging) {
    res.model_last_file = out.model_last;
    cotreg_model_save(res.model_last_file, model);
    wrote(res.model_last_file);
    nn::param_average_swap(average);  // training is over: the model now holds the averages
  }
  cotreg_model_save(model_path, model);
  wrote(model_path);
  res.steps = std::max(start, stop);
  res.epochs_done = res.steps / steps_per_epoch;
  res.checkpoint = ckpt_path;
  res.model_file = model_path;
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

}  // namespace cotreg

#include "pipeline/train/crop_set.h"

#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "common/check.h"
#include "common/rng.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/ply.h"

namespace cotreg {
namespace fs = std::filesystem;

namespace {
// Separates this seed stream from the trainer's (which mixes the config seed with the epoch).
constexpr uint64_t kCropSetDomain = 0x63726f707365742dULL;  // "cropset-"

// The file of crop pair k of scan `stem`, relative to the set's folder: clouds/<stem>_<k><side>.
std::string crop_set_cloud_name(const std::string& stem, int k, const char* side) {
  return "clouds/" + stem + "_" + std::to_string(k) + side;
}

}  // namespace

void CropSetOptions::validate() const {
  crop.validate();
  COTREG_CHECK(per_scan >= 1, "CropSetOptions: per_scan must be >= 1, got " << per_scan);
}

CropSetResult crop_set_write(const std::vector<std::string>& scans, const CropSetOptions& options,
                             const std::string& out_dir) {
  options.validate();
  COTREG_CHECK(!scans.empty(), "crop_set_write: no scans given");
  std::set<std::string> stems;
  for (const auto& s : scans)
    COTREG_CHECK(stems.insert(fs::path(s).stem().string()).second,
                 "crop_set_write: two scans share the file name " << fs::path(s).stem().string()
                                                                    << " (their crops would collide): " << s);
  // Nothing a crop set writes may replace what it did not write: another list's pairs.txt (a
  // dataset folder given as --out) or one of the scans (the crops of an earlier set re-cropped
  // into it). Checked before any work.
  const fs::path dir(out_dir);
  COTREG_CHECK(!io_is_file((dir / "pairs.txt").string()) || io_is_file((dir / "crops.json").string()),
               "crop_set_write: " << (dir / "pairs.txt").string()
                                  << " exists and no crop set wrote it (no crops.json beside it): choose another folder");
  std::vector<std::string> outputs = {(dir / "pairs.txt").string(), (dir / "crops.json").string()};
  for (const auto& s : scans)
    for (int k = 0; k < options.per_scan; ++k)
      for (const char* side : {"_src.ply", "_tgt.ply"})
        outputs.push_back((dir / crop_set_cloud_name(fs::path(s).stem().string(), k, side)).string());
  for (const auto& o : outputs)
    if (io_is_file(o))
      for (const auto& scan : scans)
        COTREG_CHECK(!io_same_file(o, scan), "crop_set_write: the crop set would write " << o << ", which is the scan " << scan);
  // Every scan is read and cropped before the first file is written: a bad scan late in the
  // list used to leave the folder with new clouds beside the last run's pairs.txt (its poses).
  CropSetResult r;
  nlohmann::json manifest_pairs = nlohmann::json::array();
  std::vector<CropPair> crops;
  for (const auto& scan_path : scans) {
    // About its own origin: a scan far from its file's (georeferenced) is re-centred, and its
    // crops and their poses are in that local frame (the manifest records the origin).
    const LocalCloud local = cloud_read_local(scan_path);
    const PointCloud& scan = local.cloud;
    const std::string stem = fs::path(scan_path).stem().string();
    const uint64_t h = rng_name_hash(fs::path(scan_path).filename().string());
    for (int k = 0; k < options.per_scan; ++k) {
      const uint64_t seed = rng_stream_seed(rng_stream_seed(options.seed ^ kCropSetDomain, static_cast<uint64_t>(k)), h);
      crops.push_back(crop_pair_make(scan, options.crop, seed, scan_path));
      const CropPair& p = crops.back();
      CropSetPair out;
      out.entry.source = crop_set_cloud_name(stem, k, "_src.ply");
      out.entry.target = crop_set_cloud_name(stem, k, "_tgt.ply");
      out.entry.has_gt = true;
      out.entry.T = p.T_gt;
      out.overlap_drawn = p.overlap_drawn;
      out.overlap_measured = p.overlap_measured;
      out.source_points = p.source.size();
      out.target_points = p.target.size();
      manifest_pairs.push_back({{"source", out.entry.source},
                                {"target", out.entry.target},
                                {"scan", scan_path},
                                {"index", k},
                                {"seed", seed},
                                {"overlap_drawn", p.overlap_drawn},
                                {"overlap_measured", p.overlap_measured},
                                {"source_points", out.source_points},
                                {"target_points", out.target_points}});
      if (!local.origin.isZero(0))
        manifest_pairs.back()["scan_origin"] = {local.origin.x(), local.origin.y(),
                                                local.origin.z()};
      r.pairs.push_back(std::move(out));
    }
  }
  std::error_code ec;
  fs::create_directories(dir / "clouds", ec);
  COTREG_CHECK(!ec, "crop_set_write: cannot create " << (fs::path(out_dir) / "clouds").string()
                                                     << ": " << ec.message());

  // An earlier set's list and manifest go before its clouds are replaced, so a write that fails
  // part-way leaves no list pairing new clouds with old poses; the new ones are written last.
  for (const char* name : {"pairs.txt", "crops.json"}) fs::remove(dir / name, ec);
  for (std::size_t i = 0; i < crops.size(); ++i) {
    ply_write((dir / r.pairs[i].entry.source).string(), crops[i].source);
    ply_write((dir / r.pairs[i].entry.target).string(), crops[i].target);
  }
  std::vector<PairEntry> entries;
  for (const auto& p : r.pairs) entries.push_back(p.entry);
  r.pair_list = (fs::path(out_dir) / "pairs.txt").string();
  r.manifest = (fs::path(out_dir) / "crops.json").string();
  pair_list_write(r.pair_list, entries);
  const CropPairOptions& c = options.crop;
  const nlohmann::json manifest = {
      {"seed", options.seed},
      {"per_scan", options.per_scan},
      {"crop",
       {{"overlap_min", c.overlap_min},
        {"overlap_max", c.overlap_max},
        {"split", c.split == CropSplit::kHorizontal ? "horizontal" : "any"},
        {"voxel", c.voxel},
        {"noise_sigma", c.noise_sigma},
        {"max_rotation_deg", c.max_rotation_deg},
        {"max_translation", c.max_translation},
        {"overlap_radius", c.overlap_radius}}},
      {"pairs", manifest_pairs}};
  io_write_file_atomic(r.manifest, manifest.dump(1) + "\n");
  return r;
}

}  // namespace cotreg

#include "pipeline/io/datasets.h"

#include <dirent.h>

#include <algorithm>
#include <set>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/threedmatch.h"

namespace cotreg {
namespace {

std::vector<std::string> subdirs(const std::string& dir) {
  std::vector<std::string> out;
  DIR* d = ::opendir(dir.c_str());
  if (!d) return out;
  while (dirent* e = ::readdir(d)) {
    const std::string n = e->d_name;
    if (n == "." || n == "..") continue;
    if (io_is_dir(dir + "/" + n)) out.push_back(n);
  }
  ::closedir(d);
  std::sort(out.begin(), out.end());
  return out;
}

std::string basename_of(const std::string& p) {
  std::string s = p;
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  const auto k = s.find_last_of('/');
  return k == std::string::npos ? s : s.substr(k + 1);
}

void add_info(Dataset* ds, const std::string& scene, const std::string& info_path) {
  if (!io_is_file(info_path)) return;
  ds->files.push_back(info_path);
  for (const auto& r : gt_info_read(info_path)) ds->info[{scene, r.target_id, r.source_id}] = r.info;
}

// One official scene folder: pairs from gt.log, clouds cloud_bin_<id>.ply.
void add_official_scene(Dataset* ds, const std::string& dir, const std::string& scene) {
  ds->files.push_back(dir + "/gt.log");
  for (const auto& r : gt_log_read(dir + "/gt.log")) {
    PairEntry e;
    e.scene = scene;
    e.target_id = r.target_id;
    e.source_id = r.source_id;
    e.source = dir + "/cloud_bin_" + std::to_string(r.source_id) + ".ply";
    e.target = dir + "/cloud_bin_" + std::to_string(r.target_id) + ".ply";
    e.T = r.T;
    e.has_gt = true;
    ds->pairs.push_back(e);
  }
  add_info(ds, scene, dir + "/gt.info");
}

}  // namespace

Dataset dataset_open(const std::string& path) {
  Dataset ds;
  ds.name = path;
  if (io_is_file(path)) {
    ds.layout = "pair-list";
    ds.files = {path};
    ds.pairs = pair_list_read(path);
    return ds;
  }
  if (!io_is_dir(path)) throw Error(path + ": no such file or folder");
  if (io_is_file(path + "/pairs.txt")) {
    ds.files = {path + "/pairs.txt"};
    ds.pairs = pairs_convert_dataset(path);
    ds.layout = io_is_dir(path + "/fragments") ? "3dmatch" : "shared-pairs";
    if (ds.layout == "3dmatch") {
      std::set<std::string> scenes;  // each scene's gt.info once
      for (const auto& e : ds.pairs)
        if (scenes.insert(e.scene).second) add_info(&ds, e.scene, path + "/gt_subset/" + e.scene + "/gt.info");
    }
    return ds;
  }
  if (io_is_file(path + "/T_target_source.txt")) {  // one pair: source.ply, target.ply
    ds.files = {path + "/T_target_source.txt"};
    ds.pairs = pairs_convert_dataset(path);
    ds.layout = "single-pair";
    return ds;
  }
  ds.layout = "3dmatch-official";
  if (io_is_file(path + "/gt.log")) {
    add_official_scene(&ds, path, basename_of(path));
    return ds;
  }
  for (const auto& s : subdirs(path))
    if (io_is_file(path + "/" + s + "/gt.log")) add_official_scene(&ds, path + "/" + s, s);
  if (ds.pairs.empty())
    throw Error(path + ": not a dataset (no pairs.txt, no gt.log, no scene folders with gt.log)");
  return ds;
}

}  // namespace cotreg

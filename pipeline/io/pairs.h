// Pair lists.
//
// Our own format ("pair list", docs/cli.md): one pair per line,
//     SOURCE_PATH TARGET_PATH [T00 T01 ... T33]
// 2 tokens (no ground truth) or 18 tokens (T: 16 numbers, row-major, p_target = T p_source).
// Relative paths are relative to the list file's folder. '#' starts a comment line.
//
// The `pairs.txt` files of ../shared/data:
//  - 3dmatch: "scene target_id source_id benchmark gt_overlap overlap_ds025 overlap_full T(16)";
//  - every other folder: "source target <extra columns...> T(16)": the first two tokens name
//    the clouds, the last 16 are T.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

namespace cotreg {

struct PairEntry {
  std::string source;  // a cloud path (pair list) or a name as in the pairs.txt
  std::string target;
  bool has_gt = false;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // p_target = T p_source
  // 3DMatch only (else empty / -1):
  std::string scene;
  std::string benchmark;
  int source_id = -1;
  int target_id = -1;
};

std::vector<PairEntry> pairs_parse_3dmatch(std::string_view text, const std::string& name);
std::vector<PairEntry> pairs_parse_generic(std::string_view text, const std::string& name);
// `base_dir` prefixes relative paths ("" keeps them as written).
std::vector<PairEntry> pair_list_parse(std::string_view text, const std::string& name,
                                       const std::string& base_dir);
std::vector<PairEntry> pair_list_read(const std::string& path);
// Writes the paths as given: a relative path is read back relative to the list's folder.
void pair_list_write(const std::string& path, const std::vector<PairEntry>& pairs);
// The entries with relative paths (relative to the working directory, as a dataset opened by a
// relative path gives them) made relative to the folder of a list at `list_path`, so that
// pair_list_read of that list finds the same files from any working directory; absolute paths
// stay. What `cotreg convert` writes.
std::vector<PairEntry> pair_list_rebase(std::vector<PairEntry> pairs, const std::string& list_path);

// Finds the cloud file a pairs.txt name refers to inside `dir`: tries NAME, NAME.ply,
// clouds/NAME.ply, clouds/frame-%06d.ply (numeric names) and NAME.bin. Throws if none exists.
std::string pairs_resolve_cloud(const std::string& dir, const std::string& name);

// Reads ../shared/data/<folder>/pairs.txt into a pair list with resolved cloud paths:
// 3dmatch → fragments/<scene>/cloud_bin_<id>.ds025.ply; other folders via pairs_resolve_cloud.
// A folder without pairs.txt but with source.ply, target.ply and T_target_source.txt (4x4,
// p_target = T p_source; lidar_hdl32_smallgicp) is that one pair.
std::vector<PairEntry> pairs_convert_dataset(const std::string& dir);

}  // namespace cotreg

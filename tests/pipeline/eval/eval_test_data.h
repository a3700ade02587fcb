// The real 3DMatch pair (0, 6) of 7-scenes-redkitchen as small test folders, for the eval tests.
#pragma once

#include <sys/stat.h>

#include <string>

#include "../test_util.h"
#include "pipeline/io/file_util.h"

namespace cotreg::test {

inline const std::string kScene = "7-scenes-redkitchen";

inline std::string fragments_dir() { return test::data_dir() + "/3dmatch/fragments/" + kScene; }

inline void copy_file(const std::string& from, const std::string& to) {
  io_write_file_atomic(to, io_read_file(from));
}

inline void make_dirs(const std::string& path) {
  std::string cur;
  for (size_t k = 0; k <= path.size(); ++k)
    if (k == path.size() || (path[k] == '/' && k > 0)) {
      cur = path.substr(0, k);
      ::mkdir(cur.c_str(), 0755);
    }
}

// The real pair (0, 6) as a 3DMatch-layout folder with its ground truth (pairs.txt + gt.info).
inline std::string make_folder_with_gt(const std::string& root) {
  make_dirs(root + "/fragments/" + kScene);
  make_dirs(root + "/gt_subset/" + kScene);
  for (const char* id : {"0", "6"})
    copy_file(fragments_dir() + "/cloud_bin_" + id + ".ds025.ply",
              root + "/fragments/" + kScene + "/cloud_bin_" + id + ".ds025.ply");
  copy_file(test::data_dir() + "/3dmatch/gt_subset/" + kScene + "/gt.info",
            root + "/gt_subset/" + kScene + "/gt.info");
  std::string pairs =
      "# scene target_id source_id benchmark gt_overlap_log overlap_ds025 overlap_full T\n";
  const std::string all = io_read_file(test::data_dir() + "/3dmatch/pairs.txt");
  for (const auto line : io_split_lines(all))
    if (line.rfind(kScene + " 0 6 ", 0) == 0) pairs += std::string(line) + "\n";
  io_write_file_atomic(root + "/pairs.txt", pairs);
  return root;
}

}  // namespace cotreg::test

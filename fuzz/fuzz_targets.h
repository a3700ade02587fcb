// One entry per parser, shared by the libFuzzer targets (fuzz_<name>.cc) and the corpus-replay
// test in the normal suite (tests/pipeline/io/fuzz_corpus_test.cc). A parser may throw
// cotreg::Error on bad input; anything else (crash, other exception, sanitizer report) is a bug.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "common/check.h"
#include "pipeline/io/kitti.h"
#include "pipeline/io/npy.h"
#include "pipeline/io/pairs.h"
#include "pipeline/io/pcd.h"
#include "pipeline/io/ply.h"
#include "pipeline/io/threedmatch.h"
#include "pipeline/io/transform_text.h"

namespace cotreg::fuzz {

using ParseFn = void (*)(std::string_view bytes);

inline void parse_ply(std::string_view b) { ply_parse(b, "fuzz.ply"); }
inline void parse_pcd(std::string_view b) { pcd_parse(b, "fuzz.pcd"); }
inline void parse_npy(std::string_view b) {
  const NpyArray a = npy_parse(b, "fuzz.npy");
  if (a.shape.size() == 2 && a.shape[1] >= 3) npy_to_cloud(a, "fuzz.npy");
}
inline void parse_kitti(std::string_view b) { kitti_bin_parse(b, "fuzz.bin"); }
inline void parse_gt_log(std::string_view b) { gt_log_parse(b, "fuzz.log"); }
inline void parse_gt_info(std::string_view b) { gt_info_parse(b, "fuzz.info"); }
inline void parse_gt_overlap(std::string_view b) { gt_overlap_parse(b, "fuzz_overlap.log"); }
inline void parse_pairs(std::string_view b) {
  // One input through the three pair-list readers; accepted if any reader accepts it.
  bool accepted = false;
  try { pairs_parse_3dmatch(b, "fuzz_pairs.txt"); accepted = true; } catch (const Error&) {}
  try { pairs_parse_generic(b, "fuzz_pairs.txt"); accepted = true; } catch (const Error&) {}
  try { pair_list_parse(b, "fuzz_list.txt", "/base"); accepted = true; } catch (const Error&) {}
  if (!accepted) throw Error("fuzz_pairs.txt: no pair-list reader accepts this input");
}
inline void parse_transform(std::string_view b) { transform_text_parse(b, "fuzz_T.txt"); }

struct Target {
  const char* name;  // also the corpus folder: fuzz/corpus/<name>/
  ParseFn fn;
};

inline const Target kTargets[] = {
    {"ply", parse_ply},         {"pcd", parse_pcd},         {"npy", parse_npy},
    {"kitti", parse_kitti},     {"gt_log", parse_gt_log},   {"gt_info", parse_gt_info},
    {"gt_overlap", parse_gt_overlap}, {"pairs", parse_pairs}, {"transform", parse_transform},
};

// Runs one input; returns normally if the parser accepted it or threw cotreg::Error.
inline void run_one(ParseFn fn, const uint8_t* data, std::size_t size) {
  try {
    fn(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const Error&) {
  }
}

}  // namespace cotreg::fuzz

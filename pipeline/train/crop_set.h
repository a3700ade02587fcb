// A fixed, seeded set of generated crop pairs written to disk as a pair list: a held-out
// evaluation / tuning set drawn from real single scans (`cotreg crops`). The pairs come from
// crop_pair_make exactly as in training, but from a seed stream of their own, so a set written
// with a seed never equals the crops a training run draws (docs/decisions.md, "Tuning the OT
// layer at inference").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/io/pairs.h"
#include "pipeline/train/crop_pairs.h"

namespace cotreg {

struct CropSetOptions {
  CropPairOptions crop;  // the generator (crop.voxel: the resampling grid of each crop)
  int per_scan = 10;     // pairs per scan, >= 1
  uint64_t seed = 1;     // pair k of scan s uses rng_stream_seed(rng_stream_seed(seed, k), hash(s's file name))

  // Throws cotreg::Error naming the bad field.
  void validate() const;
};

struct CropSetPair {
  PairEntry entry;  // clouds/<stem>_<k>_src.ply -> clouds/<stem>_<k>_tgt.ply, relative to the list
  double overlap_drawn = 0;
  double overlap_measured = 0;
  int64_t source_points = 0;
  int64_t target_points = 0;
};

struct CropSetResult {
  std::vector<CropSetPair> pairs;
  std::string pair_list;  // out_dir/pairs.txt
  std::string manifest;   // out_dir/crops.json: options, seed, per-pair overlaps and sizes
};

// Reads every scan, makes options.per_scan pairs from each, writes out_dir/clouds/*.ply,
// out_dir/pairs.txt (our pair-list format, T = ground truth) and out_dir/crops.json, each
// atomically. Same (scans' contents and file names, options) -> byte-identical files.
// Throws cotreg::Error naming the scan on an unreadable / too small scan, and on duplicate
// scan file names (their crops would collide).
CropSetResult crop_set_write(const std::vector<std::string>& scans, const CropSetOptions& options,
                             const std::string& out_dir);

}  // namespace cotreg

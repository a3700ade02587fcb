// Evaluation datasets: the pair lists `cotreg eval` accepts.
//  (a) a folder laid out like ../shared/data/3dmatch: pairs.txt + fragments/<scene>/cloud_bin_<id>.ds025.ply
//      (+ gt_subset/<scene>/gt.info for the official recall);
//  (b) the official 3DMatch benchmark layout: a scene folder (cloud_bin_*.ply, gt.log, gt.info)
//      or a folder of such scene folders;
//  (c) any other ../shared/data folder with a pairs.txt (bunny, rgbd_sequence, lidar_av2_pair, ...),
//      or with source.ply, target.ply and T_target_source.txt (lidar_hdl32_smallgicp);
//  (d) a pair-list file in our own format (see pairs.h, docs/cli.md).
#pragma once

#include <Eigen/Core>
#include <map>
#include <tuple>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/io/pairs.h"

namespace cotreg {

struct Dataset {
  std::string name;     // what was opened
  std::string layout;   // "3dmatch", "3dmatch-official", "shared-pairs", "single-pair", "pair-list"
  std::vector<PairEntry> pairs;  // cloud paths resolved
  // Official information matrices keyed by (scene, target_id, source_id).
  std::map<std::tuple<std::string, int, int>, Eigen::Matrix<double, 6, 6>> info;
  // The files read to list the pairs (pair list, pairs.txt, T_target_source.txt, gt.log,
  // gt.info), besides the clouds: what a command that writes must not replace.
  std::vector<std::string> files;
};

// Throws cotreg::Error naming the path when nothing usable is found.
Dataset dataset_open(const std::string& path);

}  // namespace cotreg

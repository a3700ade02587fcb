#include "experiments/lidar/kitti_odometry.h"

#include <Eigen/LU>

#include <cstdio>
#include <map>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/file_util.h"

namespace cotreg {

namespace {

Eigen::Matrix4d from_3x4(const std::vector<std::string_view>& tok, std::size_t first, const std::string& name,
                         std::size_t line, const char* what) {
  Eigen::Matrix4d P = Eigen::Matrix4d::Identity();
  for (int k = 0; k < 12; ++k) P(k / 4, k % 4) = io_expect_double(tok[first + k], name, line, what);
  return P;
}

bool is_comment(std::string_view line) {
  const std::size_t k = line.find_first_not_of(" \t");
  return k == std::string_view::npos || line[k] == '#';
}

}  // namespace

std::vector<Eigen::Matrix4d> kitti_poses_parse(std::string_view text, const std::string& name) {
  std::vector<Eigen::Matrix4d> poses;
  std::size_t lineno = 0;
  for (std::string_view line : io_split_lines(text)) {
    ++lineno;
    if (is_comment(line)) continue;
    const auto tok = io_split_tokens(line);
    if (tok.size() != 12)
      throw Error(name + ":" + std::to_string(lineno) + ": a pose line has 12 numbers, found " + std::to_string(tok.size()));
    poses.push_back(from_3x4(tok, 0, name, lineno, "pose"));
  }
  if (poses.empty()) throw Error(name + ": no poses");
  return poses;
}

std::vector<Eigen::Matrix4d> kitti_poses_read(const std::string& path) { return kitti_poses_parse(io_read_file(path), path); }

Eigen::Matrix4d kitti_calib_parse_tr(std::string_view text, const std::string& name) {
  std::size_t lineno = 0;
  for (std::string_view line : io_split_lines(text)) {
    ++lineno;
    const auto tok = io_split_tokens(line);
    if (tok.empty() || (tok[0] != "Tr:" && tok[0] != "Tr_velo_to_cam:")) continue;
    if (tok.size() != 13)
      throw Error(name + ":" + std::to_string(lineno) + ": the Tr line has 12 numbers, found " + std::to_string(tok.size() - 1));
    return from_3x4(tok, 1, name, lineno, "Tr");
  }
  throw Error(name + ": no 'Tr:' line (velodyne → camera calibration)");
}

Eigen::Matrix4d kitti_calib_read_tr(const std::string& path) { return kitti_calib_parse_tr(io_read_file(path), path); }

Eigen::Matrix4d kitti_calib_groups_tr(std::string_view text, const std::string& name, int seq) {
  std::size_t lineno = 0;
  for (std::string_view line : io_split_lines(text)) {
    ++lineno;
    if (is_comment(line)) continue;
    const auto tok = io_split_tokens(line);
    if (tok.size() != 13 || tok[0].empty() || tok[0].back() != ':')
      throw Error(name + ":" + std::to_string(lineno) + ": expected 'AA-BB: 12 numbers' or 'AA: 12 numbers'");
    const std::string_view range = tok[0].substr(0, tok[0].size() - 1);
    const std::size_t dash = range.find('-');
    long long lo = 0, hi = 0;
    const bool ok = dash == std::string_view::npos
                        ? io_parse_int64(range, &lo) && (hi = lo, true)
                        : io_parse_int64(range.substr(0, dash), &lo) && io_parse_int64(range.substr(dash + 1), &hi);
    if (!ok) throw Error(name + ":" + std::to_string(lineno) + ": bad sequence range '" + std::string(range) + "'");
    if (seq >= lo && seq <= hi) return from_3x4(tok, 1, name, lineno, "Tr");
  }
  throw Error(name + ": no calibration for sequence " + std::to_string(seq));
}

Eigen::Matrix4d kitti_velo_relative(const Eigen::Matrix4d& P_target, const Eigen::Matrix4d& P_source, const Eigen::Matrix4d& Tr) {
  return Tr.inverse() * P_target.inverse() * P_source * Tr;
}

std::vector<KittiPair> kitti_pairs_parse(std::string_view text, const std::string& name) {
  std::vector<KittiPair> pairs;
  std::size_t lineno = 0;
  for (std::string_view line : io_split_lines(text)) {
    ++lineno;
    if (is_comment(line)) continue;
    const auto tok = io_split_tokens(line);
    if (tok.size() != 3 && tok.size() != 19)
      throw Error(name + ":" + std::to_string(lineno) + ": expected 'seq frame0 frame1 [16 numbers]', found " +
                  std::to_string(tok.size()) + " fields");
    KittiPair p;
    p.seq = static_cast<int>(io_expect_int(tok[0], name, lineno, "seq"));
    p.target_frame = static_cast<int>(io_expect_int(tok[1], name, lineno, "frame0"));
    p.source_frame = static_cast<int>(io_expect_int(tok[2], name, lineno, "frame1"));
    if (p.seq < 0 || p.target_frame < 0 || p.source_frame < 0)
      throw Error(name + ":" + std::to_string(lineno) + ": negative sequence or frame number");
    if (tok.size() == 19) {
      p.has_T = true;
      for (int k = 0; k < 16; ++k) p.T(k / 4, k % 4) = io_expect_double(tok[3 + k], name, lineno, "T");
      if (!transform_is_rigid(p.T, 1e-4)) throw Error(name + ":" + std::to_string(lineno) + ": T is not a rigid transform");
    }
    pairs.push_back(p);
  }
  if (pairs.empty()) throw Error(name + ": no pairs");
  return pairs;
}

std::vector<KittiPair> kitti_pairs_read(const std::string& path) { return kitti_pairs_parse(io_read_file(path), path); }

std::string kitti_velodyne_path(const std::string& root, int seq, int frame) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "/sequences/%02d/velodyne/%06d.bin", seq, frame);
  return root + buf;
}

bool kitti_has_odometry(const std::string& root) { return io_is_dir(root + "/sequences"); }

std::vector<KittiResolved> kitti_resolve(const std::string& root, const std::vector<KittiPair>& pairs,
                                         const std::string& calib_groups_file) {
  std::map<int, std::vector<Eigen::Matrix4d>> poses;  // per sequence, loaded once
  std::map<int, Eigen::Matrix4d> tr;
  auto seq_dir = [&](int seq) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "/sequences/%02d", seq);
    return root + buf;
  };
  auto load_seq = [&](int seq) {
    if (poses.count(seq)) return;
    char buf[32];
    std::snprintf(buf, sizeof buf, "/poses/%02d.txt", seq);
    poses[seq] = io_is_file(root + buf) ? kitti_poses_read(root + buf) : std::vector<Eigen::Matrix4d>{};
    const std::string calib = seq_dir(seq) + "/calib.txt";
    if (io_is_file(calib)) {
      tr[seq] = kitti_calib_read_tr(calib);
    } else if (!calib_groups_file.empty() && io_is_file(calib_groups_file)) {
      tr[seq] = kitti_calib_groups_tr(io_read_file(calib_groups_file), calib_groups_file, seq);
    }
  };
  std::vector<KittiResolved> out;
  for (const KittiPair& p : pairs) {
    load_seq(p.seq);
    KittiResolved r;
    r.entry.source = kitti_velodyne_path(root, p.seq, p.source_frame);
    r.entry.target = kitti_velodyne_path(root, p.seq, p.target_frame);
    for (const std::string& f : {r.entry.source, r.entry.target})
      if (!io_is_file(f)) throw Error("kitti: missing scan " + f + " (expected the official odometry layout under " + root + ")");
    const auto& P = poses[p.seq];
    const int need = std::max(p.source_frame, p.target_frame);
    if (tr.count(p.seq) && static_cast<int>(P.size()) > need) {
      r.has_pose_T = true;
      r.pose_T = kitti_velo_relative(P[p.target_frame], P[p.source_frame], tr[p.seq]);
    }
    if (p.has_T) {
      r.entry.T = p.T;
    } else if (r.has_pose_T) {
      r.entry.T = r.pose_T;
    } else {
      char buf[96];
      std::snprintf(buf, sizeof buf, "kitti: pair %02d %06d %06d has no T and no poses/calibration to derive one", p.seq,
                    p.target_frame, p.source_frame);
      throw Error(buf);
    }
    r.entry.has_gt = true;
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace cotreg

#include "pipeline/io/pairs.h"

#include <cstdio>
#include <filesystem>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/transform_text.h"

namespace cotreg {
namespace {

Eigen::Matrix4d parse_T(const std::vector<std::string_view>& tok, std::size_t first,
                        const std::string& name, std::size_t line) {
  Eigen::Matrix4d T;
  for (int k = 0; k < 16; ++k) T(k / 4, k % 4) = io_expect_double(tok[first + k], name, line, "transform");
  transform_expect_rigid(T, name + ":" + std::to_string(line));
  return T;
}

template <typename Fn>
std::vector<PairEntry> parse_lines(std::string_view text, const std::string& name, Fn&& parse_one) {
  std::vector<PairEntry> out;
  const auto lines = io_split_lines(text);
  for (std::size_t li = 0; li < lines.size(); ++li) {
    const auto tok = io_split_tokens(lines[li]);
    if (tok.empty() || tok[0].front() == '#') continue;
    out.push_back(parse_one(tok, li + 1));
  }
  return out;
}

}  // namespace

std::vector<PairEntry> pairs_parse_3dmatch(std::string_view text, const std::string& name) {
  return parse_lines(text, name, [&](const std::vector<std::string_view>& tok, std::size_t line) {
    if (tok.size() != 23)
      throw Error(name + ":" + std::to_string(line) + ": 3DMatch pairs line needs 23 columns, got " + std::to_string(tok.size()));
    PairEntry e;
    e.scene = std::string(tok[0]);
    e.target_id = static_cast<int>(io_expect_int(tok[1], name, line, "target_id"));
    e.source_id = static_cast<int>(io_expect_int(tok[2], name, line, "source_id"));
    e.benchmark = std::string(tok[3]);
    e.target = "cloud_bin_" + std::to_string(e.target_id);
    e.source = "cloud_bin_" + std::to_string(e.source_id);
    e.T = parse_T(tok, 7, name, line);
    e.has_gt = true;
    return e;
  });
}

std::vector<PairEntry> pairs_parse_generic(std::string_view text, const std::string& name) {
  return parse_lines(text, name, [&](const std::vector<std::string_view>& tok, std::size_t line) {
    if (tok.size() < 18)
      throw Error(name + ":" + std::to_string(line) + ": pairs line needs source, target and 16 numbers, got " + std::to_string(tok.size()) + " columns");
    PairEntry e;
    e.source = std::string(tok[0]);
    e.target = std::string(tok[1]);
    e.T = parse_T(tok, tok.size() - 16, name, line);
    e.has_gt = true;
    return e;
  });
}

std::vector<PairEntry> pair_list_parse(std::string_view text, const std::string& name,
                                       const std::string& base_dir) {
  auto resolve = [&](std::string_view p) {
    std::string s(p);
    if (!base_dir.empty() && !s.empty() && s[0] != '/') s = base_dir + "/" + s;
    return s;
  };
  return parse_lines(text, name, [&](const std::vector<std::string_view>& tok, std::size_t line) {
    if (tok.size() != 2 && tok.size() != 18)
      throw Error(name + ":" + std::to_string(line) + ": pair list line needs 'SOURCE TARGET' or 'SOURCE TARGET' + 16 numbers, got " + std::to_string(tok.size()) + " columns");
    PairEntry e;
    e.source = resolve(tok[0]);
    e.target = resolve(tok[1]);
    if (tok.size() == 18) {
      e.T = parse_T(tok, 2, name, line);
      e.has_gt = true;
    }
    return e;
  });
}

std::vector<PairEntry> pair_list_read(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "" : path.substr(0, slash);
  return pair_list_parse(io_read_file(path), path, dir);
}

void pair_list_write(const std::string& path, const std::vector<PairEntry>& pairs) {
  std::string out = "# cotreg pair list: SOURCE TARGET [T(16 values, row-major, p_target = T p_source)]\n";
  char buf[64];
  for (const auto& e : pairs) {
    COTREG_CHECK(e.source.find_first_of(" \t\n") == std::string::npos && e.target.find_first_of(" \t\n") == std::string::npos,
                 "pair_list_write: paths with whitespace are not representable: " << e.source);
    out += e.source + " " + e.target;
    if (e.has_gt)
      for (int k = 0; k < 16; ++k) {
        std::snprintf(buf, sizeof buf, " %.10e", e.T(k / 4, k % 4));
        out += buf;
      }
    out += "\n";
  }
  io_write_file_atomic(path, out);
}

std::vector<PairEntry> pair_list_rebase(std::vector<PairEntry> pairs, const std::string& list_path) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::absolute(fs::path(list_path)).parent_path().lexically_normal();
  const auto rebase = [&](std::string& p) {
    if (p.empty() || fs::path(p).is_absolute()) return;
    const fs::path abs = fs::absolute(fs::path(p)).lexically_normal();
    const fs::path rel = abs.lexically_relative(dir);
    p = (rel.empty() ? abs : rel).generic_string();
  };
  for (PairEntry& e : pairs) {
    rebase(e.source);
    rebase(e.target);
  }
  return pairs;
}

std::string pairs_resolve_cloud(const std::string& dir, const std::string& name) {
  std::vector<std::string> cands = {dir + "/" + name, dir + "/" + name + ".ply", dir + "/clouds/" + name + ".ply",
                                    dir + "/" + name + ".bin"};
  long long num = 0;
  if (io_parse_int64(name, &num) && num >= 0) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "/clouds/frame-%06lld.ply", num);
    cands.push_back(dir + buf);
  }
  for (const auto& c : cands)
    if (io_is_file(c)) return c;
  throw Error(dir + ": no cloud file found for pair entry '" + name + "' (tried " + cands.front() + ", ...)");
}

std::vector<PairEntry> pairs_convert_dataset(const std::string& dir) {
  const std::string list = dir + "/pairs.txt";
  // A single-pair folder (lidar_hdl32_smallgicp): source.ply, target.ply, T_target_source.txt.
  if (!io_is_file(list) && io_is_file(dir + "/T_target_source.txt")) {
    PairEntry e;
    e.source = dir + "/source.ply";
    e.target = dir + "/target.ply";
    for (const std::string& p : {e.source, e.target})
      if (!io_is_file(p)) throw Error(dir + ": has T_target_source.txt but no " + p);
    e.T = transform_text_read(dir + "/T_target_source.txt");
    e.has_gt = true;
    return {e};
  }
  const std::string text = io_read_file(list);
  if (io_is_dir(dir + "/fragments")) {
    auto pairs = pairs_parse_3dmatch(text, list);
    for (auto& e : pairs) {
      const std::string base = dir + "/fragments/" + e.scene + "/";
      e.source = base + e.source + ".ds025.ply";
      e.target = base + e.target + ".ds025.ply";
      if (!io_is_file(e.source)) throw Error(list + ": missing fragment " + e.source);
      if (!io_is_file(e.target)) throw Error(list + ": missing fragment " + e.target);
    }
    return pairs;
  }
  auto pairs = pairs_parse_generic(text, list);
  for (auto& e : pairs) {
    e.source = pairs_resolve_cloud(dir, e.source);
    e.target = pairs_resolve_cloud(dir, e.target);
  }
  return pairs;
}

}  // namespace cotreg

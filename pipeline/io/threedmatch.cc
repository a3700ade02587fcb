#include "pipeline/io/threedmatch.h"

#include <cstdio>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/transform_text.h"

namespace cotreg {
namespace {

// Reads records made of a "i j n" line followed by `rows` lines of `rows` numbers.
template <int Rows, typename Fn>
void parse_blocks(std::string_view text, const std::string& name, const char* what, Fn&& emit) {
  const auto lines = io_split_lines(text);
  std::size_t li = 0;
  auto next_nonempty = [&](std::vector<std::string_view>* tok) {
    while (li < lines.size()) {
      *tok = io_split_tokens(lines[li++]);
      if (!tok->empty()) return true;
    }
    return false;
  };
  std::vector<std::string_view> tok;
  while (next_nonempty(&tok)) {
    const std::size_t head_line = li;
    if (tok.size() != 3)
      throw Error(name + ":" + std::to_string(head_line) + ": " + what + " record header must be 'i j n', got " + std::to_string(tok.size()) + " tokens");
    int ids[3];
    for (int k = 0; k < 3; ++k) {
      const long long v = io_expect_int(tok[k], name, head_line, what);
      if (v < 0 || v > 1000000) throw Error(name + ":" + std::to_string(head_line) + ": fragment id out of range");
      ids[k] = static_cast<int>(v);
    }
    Eigen::Matrix<double, Rows, Rows> m;
    for (int r = 0; r < Rows; ++r) {
      if (!next_nonempty(&tok))
        throw Error(name + ": truncated " + what + " record for pair (" + std::to_string(ids[0]) + ", " + std::to_string(ids[1]) + ")");
      if (tok.size() != Rows)
        throw Error(name + ":" + std::to_string(li) + ": " + what + " matrix row has " + std::to_string(tok.size()) + " numbers, expected " + std::to_string(Rows));
      for (int c = 0; c < Rows; ++c) m(r, c) = io_expect_double(tok[c], name, li, what);
    }
    emit(ids, m);
  }
}

}  // namespace

std::vector<LogRecord> gt_log_parse(std::string_view text, const std::string& name) {
  std::vector<LogRecord> out;
  parse_blocks<4>(text, name, "gt.log", [&](const int* ids, const Eigen::Matrix4d& m) {
    transform_expect_rigid(m, name + ": record (" + std::to_string(ids[0]) + ", " + std::to_string(ids[1]) + ")");
    out.push_back({ids[0], ids[1], ids[2], m});
  });
  return out;
}

std::vector<InfoRecord> gt_info_parse(std::string_view text, const std::string& name) {
  std::vector<InfoRecord> out;
  parse_blocks<6>(text, name, "gt.info", [&](const int* ids, const Eigen::Matrix<double, 6, 6>& m) {
    out.push_back({ids[0], ids[1], ids[2], m});
  });
  return out;
}

std::vector<OverlapRecord> gt_overlap_parse(std::string_view text, const std::string& name) {
  std::vector<OverlapRecord> out;
  const auto lines = io_split_lines(text);
  for (std::size_t li = 0; li < lines.size(); ++li) {
    const auto tok = io_split_tokens(lines[li], true);
    if (tok.empty()) continue;
    if (tok.size() != 3)
      throw Error(name + ":" + std::to_string(li + 1) + ": gt_overlap.log line must be 'i,j,overlap'");
    OverlapRecord r;
    r.target_id = static_cast<int>(io_expect_int(tok[0], name, li + 1, "gt_overlap.log"));
    r.source_id = static_cast<int>(io_expect_int(tok[1], name, li + 1, "gt_overlap.log"));
    r.overlap = io_expect_double(tok[2], name, li + 1, "gt_overlap.log");
    out.push_back(r);
  }
  return out;
}

std::vector<LogRecord> gt_log_read(const std::string& path) { return gt_log_parse(io_read_file(path), path); }
std::vector<InfoRecord> gt_info_read(const std::string& path) { return gt_info_parse(io_read_file(path), path); }
std::vector<OverlapRecord> gt_overlap_read(const std::string& path) { return gt_overlap_parse(io_read_file(path), path); }

void gt_log_write(const std::string& path, const std::vector<LogRecord>& records) {
  std::string out;
  char buf[128];
  for (const auto& r : records) {
    std::snprintf(buf, sizeof buf, "%d\t %d\t %d\t\n", r.target_id, r.source_id, r.num_fragments);
    out += buf;
    for (int i = 0; i < 4; ++i) {
      std::snprintf(buf, sizeof buf, " %.8e\t %.8e\t %.8e\t %.8e\t\n", r.T(i, 0), r.T(i, 1), r.T(i, 2), r.T(i, 3));
      out += buf;
    }
  }
  io_write_file_atomic(path, out);
}

}  // namespace cotreg

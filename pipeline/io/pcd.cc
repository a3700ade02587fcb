#include "pipeline/io/pcd.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "common/check.h"
#include "pipeline/io/binary_util.h"
#include "pipeline/io/file_util.h"

namespace cotreg {
namespace {

struct PcdField {
  std::string name;
  int size = 4;
  char type = 'F';
  int count = 1;
  ScalarType scalar = ScalarType::kFloat32;
};

// LZF decompression (the format PCL's binary_compressed uses). Returns false on any
// out-of-bounds reference instead of reading or writing past a buffer.
bool lzf_decompress(const unsigned char* in, std::size_t in_len, unsigned char* out, std::size_t out_len) {
  std::size_t ip = 0, op = 0;
  while (ip < in_len) {
    unsigned ctrl = in[ip++];
    if (ctrl < 32) {  // literal run of ctrl + 1 bytes
      const std::size_t len = ctrl + 1;
      if (ip + len > in_len || op + len > out_len) return false;
      std::memcpy(out + op, in + ip, len);
      ip += len;
      op += len;
    } else {  // back reference
      std::size_t len = ctrl >> 5;
      if (len == 7) {
        if (ip >= in_len) return false;
        len += in[ip++];
      }
      len += 2;
      if (ip >= in_len) return false;
      const std::size_t back = ((ctrl & 0x1f) << 8) + in[ip++] + 1;
      if (back > op || op + len > out_len) return false;
      for (std::size_t k = 0; k < len; ++k, ++op) out[op] = out[op - back];
    }
  }
  return op == out_len;
}

}  // namespace

CloudCoords pcd_parse_coords(std::string_view bytes, const std::string& name) {
  std::vector<PcdField> fields;
  long long width = -1, height = 1, points = -1;
  std::string data_kind;
  std::size_t pos = 0, line_no = 0;
  bool have_sizes = false, have_types = false;
  while (pos < bytes.size()) {
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string_view::npos) end = bytes.size();
    std::string_view line = bytes.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    const auto tok = io_split_tokens(line);
    if (tok.empty() || tok[0].front() == '#') continue;
    const std::string where = name + ": header line " + std::to_string(line_no);
    const std::string_view key = tok[0];
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    if (key == "FIELDS") {
      fields.clear();
      for (std::size_t k = 1; k < tok.size(); ++k) fields.push_back({std::string(tok[k])});
    } else if (key == "SIZE" || key == "TYPE" || key == "COUNT") {
      if (tok.size() != fields.size() + 1) throw Error(where + ": " + std::string(key) + " has " + std::to_string(tok.size() - 1) + " entries for " + std::to_string(fields.size()) + " fields");
      for (std::size_t k = 0; k < fields.size(); ++k) {
        if (key == "TYPE") {
          if (tok[k + 1].size() != 1 || std::string_view("FIU").find(tok[k + 1][0]) == std::string_view::npos)
            throw Error(where + ": bad TYPE '" + io_excerpt(tok[k + 1], 10) + "'");
          fields[k].type = tok[k + 1][0];
          have_types = true;
        } else {
          long long v = 0;
          if (!io_parse_int64(tok[k + 1], &v) || v < 1 || v > (key == "SIZE" ? 8 : 100000))
            throw Error(where + ": bad " + std::string(key) + " entry");
          if (key == "SIZE") { fields[k].size = static_cast<int>(v); have_sizes = true; }
          else fields[k].count = static_cast<int>(v);
        }
      }
    } else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      long long v = 0;
      if (tok.size() != 2 || !io_parse_int64(tok[1], &v) || v < 0) throw Error(where + ": bad " + std::string(key));
      (key == "WIDTH" ? width : key == "HEIGHT" ? height : points) = v;
    } else if (key == "DATA") {
      if (tok.size() != 2) throw Error(where + ": bad DATA line");
      data_kind = std::string(tok[1]);
      break;
    } else {
      throw Error(where + ": unknown header keyword '" + io_excerpt(key, 40) + "'");
    }
  }
  if (data_kind.empty()) throw Error(name + ": truncated header (no DATA line)");
  if (fields.empty()) throw Error(name + ": header has no FIELDS");
  if (!have_sizes || !have_types) throw Error(name + ": header lacks SIZE or TYPE");
  long long area = -1;  // WIDTH x HEIGHT, when it fits (a crafted header can overflow it)
  if (width >= 0 && __builtin_mul_overflow(width, height, &area))
    throw Error(name + ": WIDTH x HEIGHT = " + std::to_string(width) + " x " +
                std::to_string(height) + " overflows");
  if (points < 0) {
    if (width < 0) throw Error(name + ": header has neither POINTS nor WIDTH");
    points = area;
  }
  if (width >= 0 && area != points)
    throw Error(name + ": WIDTH x HEIGHT = " + std::to_string(area) +
                " but POINTS = " + std::to_string(points));
  for (auto& f : fields) {
    bool ok = true;
    const bool is_signed = f.type == 'I';
    if (f.type == 'F') {
      ok = f.size == 4 || f.size == 8;
      f.scalar = f.size == 4 ? ScalarType::kFloat32 : ScalarType::kFloat64;
    } else if (f.size == 1) {
      f.scalar = is_signed ? ScalarType::kInt8 : ScalarType::kUInt8;
    } else if (f.size == 2) {
      f.scalar = is_signed ? ScalarType::kInt16 : ScalarType::kUInt16;
    } else if (f.size == 4) {
      f.scalar = is_signed ? ScalarType::kInt32 : ScalarType::kUInt32;
    } else if (f.size == 8) {
      f.scalar = is_signed ? ScalarType::kInt64 : ScalarType::kUInt64;
    } else {
      ok = false;
    }
    if (!ok) throw Error(name + ": field '" + io_excerpt(f.name, 40) + "' has unsupported SIZE " + std::to_string(f.size) + " for TYPE " + f.type);
  }
  // Locate x y z (and normals) as (field, byte offset within a point record).
  int fx = -1, fy = -1, fz = -1, fnx = -1, fny = -1, fnz = -1;
  for (std::size_t k = 0; k < fields.size(); ++k) {
    const auto& n = fields[k].name;
    int* slot = n == "x" ? &fx : n == "y" ? &fy : n == "z" ? &fz : n == "normal_x" ? &fnx
              : n == "normal_y" ? &fny : n == "normal_z" ? &fnz : nullptr;
    if (slot) *slot = static_cast<int>(k);
  }
  if (fx < 0 || fy < 0 || fz < 0) throw Error(name + ": FIELDS lacks x, y or z");
  const bool want_normals = fnx >= 0 && fny >= 0 && fnz >= 0;
  const int wanted[6] = {fx, fy, fz, fnx, fny, fnz};
  const int nwanted = want_normals ? 6 : 3;

  std::size_t record = 0;
  std::vector<std::size_t> offset(fields.size());
  for (std::size_t k = 0; k < fields.size(); ++k) {
    offset[k] = record;
    record += static_cast<std::size_t>(fields[k].size) * fields[k].count;
  }
  const std::string_view body = bytes.substr(std::min(pos, bytes.size()));
  CloudCoords cloud;
  auto store = [&](long long i, int w, double v) {
    if (!std::isfinite(v) || std::fabs(v) > 3.0e38)
      throw Error(name + ": point " + std::to_string(i) + " field '" + fields[wanted[w]].name + "' is NaN/Inf or out of float range");
    if (w < 3) cloud.points(i, w) = v;  // double: cloud_coords.h decides the frame
    else cloud.normals(i, w - 3) = static_cast<float>(v);
  };

  if (data_kind == "ascii") {
    std::size_t nvalues = 0;
    for (const auto& f : fields) nvalues += f.count;
    if (static_cast<unsigned long long>(points) > body.size() / (2 * nvalues) + 1)
      throw Error(name + ": POINTS = " + std::to_string(points) + " is more than the ascii body holds (truncated?)");
    cloud.points.resize(points, 3);
    if (want_normals) cloud.normals.resize(points, 3);
    const auto lines = io_split_lines(body);
    std::vector<std::size_t> first(fields.size());  // first token of each field in a line
    for (std::size_t k = 0, acc = 0; k < fields.size(); ++k) { first[k] = acc; acc += fields[k].count; }
    long long i = 0;
    std::size_t li = 0;
    for (; i < points; ++li) {
      if (li >= lines.size()) throw Error(name + ": truncated ascii body: " + std::to_string(i) + " of " + std::to_string(points) + " points");
      const auto tok = io_split_tokens(lines[li]);
      if (tok.empty()) continue;
      if (tok.size() != nvalues) throw Error(name + ": ascii point " + std::to_string(i) + " has " + std::to_string(tok.size()) + " values, expected " + std::to_string(nvalues));
      for (int w = 0; w < nwanted; ++w) {
        const std::string_view t = tok[first[wanted[w]]];
        double v = 0;
        if (!io_parse_double(t, &v)) {
          if (t.find_first_of("nNiI") != std::string_view::npos)
            throw Error(name + ": point " + std::to_string(i) + " has a NaN/Inf value '" + io_excerpt(t, 20) + "'");
          throw Error(name + ": point " + std::to_string(i) + ": bad number '" + io_excerpt(t, 20) + "'");
        }
        store(i, w, v);
      }
      ++i;
    }
    return cloud;
  }

  std::string decompressed;
  std::string_view raw;
  bool soa = false;  // binary_compressed stores each field for all points in turn
  if (data_kind == "binary") {
    if (record == 0 || static_cast<unsigned long long>(points) > body.size() / record)
      throw Error(name + ": truncated binary body: " + std::to_string(body.size()) + " bytes for " + std::to_string(points) + " points of " + std::to_string(record) + " bytes");
    raw = body;
  } else if (data_kind == "binary_compressed") {
    if (body.size() < 8) throw Error(name + ": truncated binary_compressed body (no size words)");
    uint32_t csize = 0, usize = 0;
    std::memcpy(&csize, body.data(), 4);
    std::memcpy(&usize, body.data() + 4, 4);
    if (csize > body.size() - 8) throw Error(name + ": binary_compressed body truncated (" + std::to_string(csize) + " compressed bytes announced)");
    // Divided, not multiplied: POINTS x record can wrap to a small size and pass.
    if (record == 0 || usize % record != 0 ||
        static_cast<unsigned long long>(points) != usize / record)
      throw Error(name + ": binary_compressed uncompressed size " + std::to_string(usize) + " does not match POINTS x record size");
    decompressed.resize(usize);
    if (!lzf_decompress(reinterpret_cast<const unsigned char*>(body.data()) + 8, csize,
                        reinterpret_cast<unsigned char*>(decompressed.data()), usize))
      throw Error(name + ": corrupt LZF data in binary_compressed body");
    raw = decompressed;
    soa = true;
  } else {
    throw Error(name + ": unknown DATA kind '" + io_excerpt(data_kind, 40) + "'");
  }
  cloud.points.resize(points, 3);
  if (want_normals) cloud.normals.resize(points, 3);
  const auto* base = reinterpret_cast<const unsigned char*>(raw.data());
  for (long long i = 0; i < points; ++i) {
    for (int w = 0; w < nwanted; ++w) {
      const PcdField& f = fields[wanted[w]];
      const std::size_t at = soa ? offset[wanted[w]] * static_cast<std::size_t>(points) + static_cast<std::size_t>(i) * f.size * f.count
                                 : static_cast<std::size_t>(i) * record + offset[wanted[w]];
      store(i, w, scalar_decode(base + at, f.scalar, false));
    }
  }
  return cloud;
}

PointCloud pcd_parse(std::string_view bytes, const std::string& name) {
  return cloud_coords_file_frame(pcd_parse_coords(bytes, name), name);
}

PointCloud pcd_read(const std::string& path) { return pcd_parse(io_read_file(path), path); }

}  // namespace cotreg

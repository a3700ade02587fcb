#include "pipeline/io/ply.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "common/check.h"
#include "pipeline/io/binary_util.h"
#include "pipeline/io/file_util.h"

namespace cotreg {
namespace {

enum class PlyFormat { kAscii, kBinaryLE, kBinaryBE };

struct PlyProperty {
  std::string name;
  ScalarType type = ScalarType::kFloat32;
  bool is_list = false;
  ScalarType count_type = ScalarType::kUInt8;
};

struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> props;
};

bool ply_scalar_type(std::string_view s, ScalarType* t) {
  if (s == "char" || s == "int8") *t = ScalarType::kInt8;
  else if (s == "uchar" || s == "uint8") *t = ScalarType::kUInt8;
  else if (s == "short" || s == "int16") *t = ScalarType::kInt16;
  else if (s == "ushort" || s == "uint16") *t = ScalarType::kUInt16;
  else if (s == "int" || s == "int32") *t = ScalarType::kInt32;
  else if (s == "uint" || s == "uint32") *t = ScalarType::kUInt32;
  else if (s == "float" || s == "float32") *t = ScalarType::kFloat32;
  else if (s == "double" || s == "float64") *t = ScalarType::kFloat64;
  else return false;
  return true;
}

// Cursor over the body: binary bytes or ascii tokens.
struct PlyBody {
  std::string_view bytes;
  std::size_t pos = 0;
  PlyFormat format = PlyFormat::kAscii;
  const std::string* name = nullptr;

  [[noreturn]] void fail(const std::string& what) const { throw Error(*name + ": " + what); }
  int line() const {
    return 1 + static_cast<int>(std::count(bytes.begin(), bytes.begin() + pos, '\n'));
  }
  static bool blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

  // ASCII items are lines: an item starts on a new line (blank lines skipped) and ends with it,
  // so a row with more or fewer values than the header declares is an error, not a shift of
  // every later vertex by a value.
  void begin_item() {
    if (format != PlyFormat::kAscii) return;
    while (pos < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[pos]))) ++pos;
  }
  void end_item(const std::string& element, long long i) {
    if (format != PlyFormat::kAscii) return;
    while (pos < bytes.size() && blank(bytes[pos])) ++pos;
    if (pos < bytes.size() && bytes[pos] != '\n')
      fail("line " + std::to_string(line()) + ": " + element + " " + std::to_string(i) +
           " has more values than the header's properties");
    if (pos < bytes.size()) ++pos;
  }

  double next(ScalarType t) {
    if (format == PlyFormat::kAscii) {
      while (pos < bytes.size() && blank(bytes[pos])) ++pos;
      std::size_t end = pos;
      while (end < bytes.size() && !std::isspace(static_cast<unsigned char>(bytes[end]))) ++end;
      if (end == pos && pos < bytes.size())
        fail("line " + std::to_string(line()) + " has fewer values than the header's properties");
      if (end == pos) fail("truncated ascii body (ran out of values)");
      const std::string_view tok = bytes.substr(pos, end - pos);
      pos = end;
      double v = 0;
      if (io_parse_double(tok, &v)) return v;
      // io_parse_double rejects NaN/Inf; report them as such.
      if (tok.find_first_of("nNiI") != std::string_view::npos) fail("NaN/Inf value '" + io_excerpt(tok, 20) + "' in ascii body");
      fail("bad number '" + io_excerpt(tok, 20) + "' in ascii body");
    }
    const int n = scalar_size(t);
    if (bytes.size() - pos < static_cast<std::size_t>(n)) fail("truncated binary body");
    const double v = scalar_decode(reinterpret_cast<const unsigned char*>(bytes.data()) + pos, t,
                                   format == PlyFormat::kBinaryBE);
    pos += n;
    return v;
  }
};

}  // namespace

CloudCoords ply_parse_coords(std::string_view bytes, const std::string& name) {
  // ---- header
  std::size_t pos = 0;
  auto next_line = [&](std::string_view* line) {
    if (pos >= bytes.size()) return false;
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string_view::npos) end = bytes.size();
    *line = bytes.substr(pos, end - pos);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos = end + 1;
    return true;
  };
  std::string_view line;
  if (!next_line(&line) || line != "ply") throw Error(name + ": not a PLY file (missing 'ply' magic)");
  bool have_format = false, have_end = false;
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::size_t line_no = 1;
  while (next_line(&line)) {
    ++line_no;
    const auto tok = io_split_tokens(line);
    const std::string where = name + ": header line " + std::to_string(line_no);
    if (tok.empty()) continue;
    if (tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "end_header") { have_end = true; break; }
    if (tok[0] == "format") {
      if (tok.size() != 3) throw Error(where + ": malformed format line");
      if (tok[1] == "ascii") format = PlyFormat::kAscii;
      else if (tok[1] == "binary_little_endian") format = PlyFormat::kBinaryLE;
      else if (tok[1] == "binary_big_endian") format = PlyFormat::kBinaryBE;
      else throw Error(where + ": unknown format '" + io_excerpt(tok[1], 40) + "'");
      have_format = true;
    } else if (tok[0] == "element") {
      long long count = 0;
      if (tok.size() != 3 || !io_parse_int64(tok[2], &count) || count < 0)
        throw Error(where + ": malformed element line");
      elements.push_back({std::string(tok[1]), count, {}});
    } else if (tok[0] == "property") {
      if (elements.empty()) throw Error(where + ": property before any element");
      PlyProperty p;
      if (tok.size() == 5 && tok[1] == "list") {
        p.is_list = true;
        if (!ply_scalar_type(tok[2], &p.count_type) || !ply_scalar_type(tok[3], &p.type))
          throw Error(where + ": unknown list property type");
        if (p.count_type == ScalarType::kFloat32 || p.count_type == ScalarType::kFloat64)
          throw Error(where + ": list count type must be an integer");
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        if (!ply_scalar_type(tok[1], &p.type))
          throw Error(where + ": unknown property type '" + io_excerpt(tok[1], 40) + "'");
        p.name = std::string(tok[2]);
      } else {
        throw Error(where + ": malformed property line");
      }
      elements.back().props.push_back(p);
    } else {
      throw Error(where + ": unknown header keyword '" + io_excerpt(tok[0], 40) + "'");
    }
  }
  if (!have_end) throw Error(name + ": truncated header (no end_header)");
  if (!have_format) throw Error(name + ": header has no format line");

  int vertex_el = -1;
  for (std::size_t e = 0; e < elements.size(); ++e)
    if (elements[e].name == "vertex") { vertex_el = static_cast<int>(e); break; }
  if (vertex_el < 0) throw Error(name + ": no 'vertex' element");
  const PlyElement& vel = elements[vertex_el];
  int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1;
  for (std::size_t k = 0; k < vel.props.size(); ++k) {
    const auto& p = vel.props[k];
    int* slot = p.name == "x" ? &ix : p.name == "y" ? &iy : p.name == "z" ? &iz
              : p.name == "nx" ? &inx : p.name == "ny" ? &iny : p.name == "nz" ? &inz : nullptr;
    if (slot) {
      if (p.is_list) throw Error(name + ": vertex property '" + io_excerpt(p.name, 40) + "' is a list");
      *slot = static_cast<int>(k);
    }
  }
  if (ix < 0 || iy < 0 || iz < 0) throw Error(name + ": vertex element lacks x, y or z");
  const bool want_normals = inx >= 0 && iny >= 0 && inz >= 0;

  PlyBody body{bytes, pos, format, &name};
  const std::size_t remaining = bytes.size() - std::min(pos, bytes.size());
  body.pos = std::min(pos, bytes.size());
  // Every item takes at least one byte per property (binary) or two characters (ascii):
  // reject absurd counts before allocating.
  auto check_count = [&](const PlyElement& el) {
    const std::size_t min_bytes = format == PlyFormat::kAscii ? 2 : 1;
    const std::size_t nprop = std::max<std::size_t>(el.props.size(), 1);
    if (el.props.empty()) return;
    // + 1: the last line may lack its newline.
    if (static_cast<unsigned long long>(el.count) > (remaining + 1) / (min_bytes * nprop))
      throw Error(name + ": element '" + io_excerpt(el.name, 40) + "' claims " + std::to_string(el.count) +
                  " items, more than the file holds (truncated?)");
  };

  CloudCoords cloud;
  for (int e = 0; e <= vertex_el; ++e) {
    const PlyElement& el = elements[e];
    check_count(el);
    const bool is_vertex = e == vertex_el;
    if (is_vertex) {
      cloud.points.resize(el.count, 3);
      if (want_normals) cloud.normals.resize(el.count, 3);
    }
    // Fast path: binary vertex element of fixed-size scalars.
    if (el.props.empty()) continue;  // a count alone: nothing to read
    for (long long i = 0; i < el.count; ++i) {
      body.begin_item();
      for (std::size_t k = 0; k < el.props.size(); ++k) {
        const PlyProperty& p = el.props[k];
        if (p.is_list) {
          const double cnt = body.next(p.count_type);
          if (cnt < 0 || cnt > 1e7) body.fail("bad list length in element '" + io_excerpt(el.name, 40) + "'");
          for (long long c = 0; c < static_cast<long long>(cnt); ++c) body.next(p.type);
          continue;
        }
        const double v = body.next(p.type);
        if (!is_vertex) continue;
        const int kk = static_cast<int>(k);
        if (kk == ix || kk == iy || kk == iz || (want_normals && (kk == inx || kk == iny || kk == inz))) {
          if (!std::isfinite(v) || std::fabs(v) > 3.0e38)
            body.fail("vertex " + std::to_string(i) + " property '" + p.name + "' is NaN/Inf or out of float range");
          if (kk == ix) cloud.points(i, 0) = v;  // double: cloud_coords.h decides the frame
          else if (kk == iy) cloud.points(i, 1) = v;
          else if (kk == iz) cloud.points(i, 2) = v;
          else if (kk == inx) cloud.normals(i, 0) = static_cast<float>(v);
          else if (kk == iny) cloud.normals(i, 1) = static_cast<float>(v);
          else cloud.normals(i, 2) = static_cast<float>(v);
        }
      }
      body.end_item(el.name, i);
    }
  }
  return cloud;
}

PointCloud ply_parse(std::string_view bytes, const std::string& name) {
  return cloud_coords_file_frame(ply_parse_coords(bytes, name), name);
}

PointCloud ply_read(const std::string& path) { return ply_parse(io_read_file(path), path); }

std::string ply_serialize(const PointCloud& cloud) {
  point_cloud_validate(cloud, "ply_write");
  const bool normals = cloud.has_normals();
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by cotreg\nelement vertex " +
                    std::to_string(cloud.size()) +
                    "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  out += "end_header\n";
  const std::size_t header = out.size();
  const int stride = normals ? 6 : 3;
  out.resize(header + static_cast<std::size_t>(cloud.size()) * stride * 4);
  char* dst = out.data() + header;
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    float row[6];
    for (int c = 0; c < 3; ++c) row[c] = cloud.points(i, c);
    if (normals) for (int c = 0; c < 3; ++c) row[3 + c] = cloud.normals(i, c);
    std::memcpy(dst, row, stride * 4);  // x86-64: little-endian
    dst += stride * 4;
  }
  return out;
}

void ply_write(const std::string& path, const PointCloud& cloud) {
  io_write_file_atomic(path, ply_serialize(cloud));
}

}  // namespace cotreg

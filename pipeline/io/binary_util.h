// Endian-aware scalar decoding shared by the binary parsers (PLY, PCD, NPY).
#pragma once

#include <cstdint>
#include <cstring>

namespace cotreg {

enum class ScalarType { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kInt64, kUInt64, kFloat32, kFloat64 };

inline int scalar_size(ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: case ScalarType::kUInt8: return 1;
    case ScalarType::kInt16: case ScalarType::kUInt16: return 2;
    case ScalarType::kInt32: case ScalarType::kUInt32: case ScalarType::kFloat32: return 4;
    default: return 8;
  }
}

// Decodes one scalar at p (scalar_size(t) readable bytes); big_endian swaps bytes.
inline double scalar_decode(const unsigned char* p, ScalarType t, bool big_endian) {
  unsigned char b[8];
  const int n = scalar_size(t);
  for (int i = 0; i < n; ++i) b[i] = big_endian ? p[n - 1 - i] : p[i];
  switch (t) {
    case ScalarType::kInt8: { int8_t v; std::memcpy(&v, b, 1); return v; }
    case ScalarType::kUInt8: return b[0];
    case ScalarType::kInt16: { int16_t v; std::memcpy(&v, b, 2); return v; }
    case ScalarType::kUInt16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
    case ScalarType::kInt32: { int32_t v; std::memcpy(&v, b, 4); return v; }
    case ScalarType::kUInt32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
    case ScalarType::kInt64: { int64_t v; std::memcpy(&v, b, 8); return static_cast<double>(v); }
    case ScalarType::kUInt64: { uint64_t v; std::memcpy(&v, b, 8); return static_cast<double>(v); }
    case ScalarType::kFloat32: { float v; std::memcpy(&v, b, 4); return v; }
    case ScalarType::kFloat64: { double v; std::memcpy(&v, b, 8); return v; }
  }
  return 0;
}

}  // namespace cotreg

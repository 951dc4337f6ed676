#pragma once
// Private to the PCD/PLY readers: one scalar field of a binary record.
#include <bit>
#include <cstdint>
#include <cstring>

namespace cairn::detail {

enum class ScalarType { kInt, kUint, kFloat };

struct Field {
  ScalarType type = ScalarType::kFloat;
  int size = 4;    // bytes: 1, 2, 4 or 8
  int offset = 0;  // within a record
};

inline bool ValidScalar(ScalarType t, int size) {
  if (t == ScalarType::kFloat) return size == 4 || size == 8;
  return size == 1 || size == 2 || size == 4 || size == 8;
}

// Reads one scalar as double; `swap` for big-endian data.
inline double LoadScalar(const char* p, const Field& f, bool swap) {
  unsigned char b[8];
  std::memcpy(b, p, f.size);
  if (swap)
    for (int i = 0; i < f.size / 2; ++i) std::swap(b[i], b[f.size - 1 - i]);
  switch (f.type) {
    case ScalarType::kFloat:
      if (f.size == 4) {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    case ScalarType::kInt:
      switch (f.size) {
        case 1: {
          int8_t v;
          std::memcpy(&v, b, 1);
          return v;
        }
        case 2: {
          int16_t v;
          std::memcpy(&v, b, 2);
          return v;
        }
        case 4: {
          int32_t v;
          std::memcpy(&v, b, 4);
          return v;
        }
        default: {
          int64_t v;
          std::memcpy(&v, b, 8);
          return static_cast<double>(v);
        }
      }
    case ScalarType::kUint:
      switch (f.size) {
        case 1: return b[0];
        case 2: {
          uint16_t v;
          std::memcpy(&v, b, 2);
          return v;
        }
        case 4: {
          uint32_t v;
          std::memcpy(&v, b, 4);
          return v;
        }
        default: {
          uint64_t v;
          std::memcpy(&v, b, 8);
          return static_cast<double>(v);
        }
      }
  }
  return 0.0;
}

}  // namespace cairn::detail

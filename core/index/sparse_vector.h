#pragma once
// Sparse unit vectors: the TF-IDF bags of visual words (an image has about
// 1,000 of the vocabulary's words).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace cairn {

// Stored bags name their entries with 16 bits (docs/FORMATS.md, image_bow).
inline constexpr size_t kMaxSparseDim = 65536;

// Entries sorted by index, no repeats; unit L2 norm when not empty.
struct SparseVector {
  std::vector<uint32_t> index;
  std::vector<float> value;
  size_t size() const { return index.size(); }
  bool operator==(const SparseVector&) const = default;
};

inline float Dot(const SparseVector& a, const SparseVector& b) {
  float s = 0.f;
  for (size_t i = 0, j = 0; i < a.size() && j < b.size();) {
    if (a.index[i] < b.index[j]) {
      ++i;
    } else if (b.index[j] < a.index[i]) {
      ++j;
    } else {
      s += a.value[i++] * b.value[j++];
    }
  }
  return s;
}

}  // namespace cairn

#include <algorithm>
#include <cmath>
#include <cstring>

#include "descriptors/local_features.h"

namespace cairn {

std::string SerializeLocalFeatures(const LocalFeatures& f) {
  const uint16_t n = static_cast<uint16_t>(f.size()), dim = static_cast<uint16_t>(f.features.cols());
  std::string out(8 + static_cast<size_t>(n) * (12 + dim), '\0');
  std::memcpy(out.data(), "LFX1", 4);
  std::memcpy(out.data() + 4, &n, 2);
  std::memcpy(out.data() + 6, &dim, 2);
  for (size_t i = 0; i < n; ++i) std::memcpy(out.data() + 8 + i * 12, f.keypoints[i].data(), 12);
  char* q = out.data() + 8 + static_cast<size_t>(n) * 12;
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < dim; ++j)
      *q++ = static_cast<char>(std::clamp(static_cast<int>(std::lround(f.features(i, j) * 255.f)), 0, 255));
  return out;
}

Result<LocalFeatures> DeserializeLocalFeatures(std::string_view blob) {
  if (blob.size() < 8 || std::memcmp(blob.data(), "LFX1", 4) != 0)
    return MakeError("local feature blob: bad magic or shorter than its 8-byte header");
  uint16_t n, dim;
  std::memcpy(&n, blob.data() + 4, 2);
  std::memcpy(&dim, blob.data() + 6, 2);
  if (dim == 0 || blob.size() != 8 + static_cast<size_t>(n) * (12 + dim))
    return MakeError("local feature blob: size does not match its count and dimension");
  LocalFeatures f;
  f.keypoints.resize(n);
  for (size_t i = 0; i < n; ++i) std::memcpy(f.keypoints[i].data(), blob.data() + 8 + i * 12, 12);
  f.features.resize(n, dim);
  const unsigned char* q = reinterpret_cast<const unsigned char*>(blob.data()) + 8 + static_cast<size_t>(n) * 12;
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < dim; ++j) f.features(i, j) = *q++ / 255.f;
    const float norm = f.features.row(i).norm();
    if (norm > 0) f.features.row(i) /= norm;
  }
  return f;
}

}  // namespace cairn

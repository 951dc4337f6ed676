#include "geometry/voxel.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <utility>
#include <vector>

namespace cairn {

namespace {

// Cell coordinates packed into one key in (x, y, z) lexicographic order,
// each axis offset by its minimum so the key is as short as the cloud.
struct CellKeys {
  std::vector<uint64_t> key;
  int bits = 0;
};

template <class Coord>
CellKeys PackCells(const std::vector<Eigen::Vector3f>& pts, Coord coord) {
  CellKeys out;
  std::array<uint32_t, 3> lo{UINT32_MAX, UINT32_MAX, UINT32_MAX}, hi{0, 0, 0};
  for (const Eigen::Vector3f& p : pts)
    for (int a = 0; a < 3; ++a) {
      const uint32_t c = coord(p[a]);
      lo[a] = std::min(lo[a], c);
      hi[a] = std::max(hi[a], c);
    }
  std::array<int, 3> w{};
  for (int a = 0; a < 3 && !pts.empty(); ++a)
    while (w[a] < 32 && (static_cast<uint64_t>(hi[a] - lo[a]) >> w[a]) != 0) ++w[a];
  out.bits = w[0] + w[1] + w[2];  // at most 63: coordinates have 21 bits
  out.key.resize(pts.size());
  for (size_t i = 0; i < pts.size(); ++i)
    out.key[i] = (static_cast<uint64_t>(coord(pts[i].x()) - lo[0]) << (w[1] + w[2])) |
                 (static_cast<uint64_t>(coord(pts[i].y()) - lo[1]) << w[2]) |
                 static_cast<uint64_t>(coord(pts[i].z()) - lo[2]);
  return out;
}

// Indices in key order, equal keys in index order (LSD radix sort, 11-bit
// digits): a hash map insert per point cost about three times more.
std::vector<uint32_t> StableOrder(const CellKeys& k) {
  const size_t n = k.key.size();
  std::vector<uint32_t> order(n), next(n);
  std::iota(order.begin(), order.end(), 0u);
  constexpr int kDigit = 11;
  constexpr uint64_t kMask = (1u << kDigit) - 1;
  std::vector<uint32_t> count(1u << kDigit);
  for (int shift = 0; shift < k.bits; shift += kDigit) {
    std::fill(count.begin(), count.end(), 0u);
    for (size_t i = 0; i < n; ++i) ++count[(k.key[i] >> shift) & kMask];
    uint32_t sum = 0;
    for (auto& c : count) sum += std::exchange(c, sum);
    for (uint32_t i : order) next[count[(k.key[i] >> shift) & kMask]++] = i;
    order.swap(next);
  }
  return order;
}

}  // namespace

PointCloud VoxelDownsample(const PointCloud& cloud, float voxel_size_m) {
  if (voxel_size_m <= 0.f || cloud.empty()) {
    PointCloud copy;
    copy.xyz = cloud.xyz;
    copy.intensity = cloud.intensity;
    return copy;
  }
  const float inv = 1.0f / voxel_size_m;
  // 21 bits per axis covers +-1e6 voxels: +-200 km at 0.2 m.
  const CellKeys keys = PackCells(cloud.xyz, [inv](float v) {
    const int64_t k = static_cast<int64_t>(std::floor(v * inv)) + (1 << 20);
    return static_cast<uint32_t>(std::clamp<int64_t>(k, 0, (1 << 21) - 1));
  });
  // Points of a voxel summed in input order, voxels emitted in key order:
  // the result does not depend on input order.
  PointCloud out;
  const std::vector<uint32_t> order = StableOrder(keys);
  for (size_t a = 0; a < order.size();) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double intensity = 0;
    size_t b = a;
    for (; b < order.size() && keys.key[order[b]] == keys.key[order[a]]; ++b) {
      sum += cloud.xyz[order[b]].cast<double>();
      intensity += cloud.intensity[order[b]];
    }
    const double n = static_cast<double>(b - a);
    out.push_back((sum / n).cast<float>(), static_cast<float>(intensity / n));
    a = b;
  }
  return out;
}

PointCloud RemoveIsolatedPoints(const PointCloud& cloud, float cell_m, int min_points) {
  const float inv = 1.0f / cell_m;
  const CellKeys keys = PackCells(cloud.xyz, [inv](float v) {
    return static_cast<uint32_t>((static_cast<int64_t>(std::floor(v * inv)) + (1 << 20)) & 0x1FFFFF);
  });
  const std::vector<uint32_t> order = StableOrder(keys);
  std::vector<char> keep(cloud.size(), 0);
  for (size_t a = 0; a < order.size();) {
    size_t b = a;
    while (b < order.size() && keys.key[order[b]] == keys.key[order[a]]) ++b;
    if (static_cast<int64_t>(b - a) >= min_points)
      for (size_t j = a; j < b; ++j) keep[order[j]] = 1;
    a = b;
  }
  PointCloud out;
  out.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i)
    if (keep[i]) out.push_back(cloud.xyz[i], cloud.intensity[i]);
  return out;
}

}  // namespace cairn

#pragma once
// A LiDAR point cloud: float32 xyz + intensity, with optional per-point ring
// index and time offset. Structure of arrays so codecs and descriptors can
// take the column they need without copying.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace cairn {

struct PointCloud {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<float> intensity;  // same length as xyz
  std::vector<uint16_t> ring;    // empty, or same length as xyz
  std::vector<float> time_s;     // empty, or same length as xyz (offset from scan start)

  size_t size() const { return xyz.size(); }
  bool empty() const { return xyz.empty(); }
  bool has_ring() const { return !ring.empty(); }
  bool has_time() const { return !time_s.empty(); }
  void reserve(size_t n) {
    xyz.reserve(n);
    intensity.reserve(n);
  }
  void push_back(const Eigen::Vector3f& p, float i) {
    xyz.push_back(p);
    intensity.push_back(i);
  }
  // True when every optional column is either absent or as long as xyz.
  bool consistent() const {
    return intensity.size() == xyz.size() && (ring.empty() || ring.size() == xyz.size()) &&
           (time_s.empty() || time_s.size() == xyz.size());
  }
};

struct Aabb {
  Eigen::Vector3f min = Eigen::Vector3f::Constant(0.f);
  Eigen::Vector3f max = Eigen::Vector3f::Constant(0.f);
};

// Axis-aligned bounds of a cloud; zero box when empty.
Aabb Bounds(const PointCloud& cloud);

}  // namespace cairn

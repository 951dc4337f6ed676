#pragma once
// 3D kd-tree over a point array (nanoflann, kept out of this header).
#include <Eigen/Core>
#include <memory>
#include <vector>

namespace cairn {

class KdTree3 {
 public:
  // Keeps a pointer to the points' buffer: it must outlive the tree and not
  // change (moving the vector is fine; resizing it is not).
  explicit KdTree3(const std::vector<Eigen::Vector3f>& points);
  ~KdTree3();
  KdTree3(KdTree3&&) noexcept;
  // Up to k nearest neighbours, nearest first; returns how many were found.
  size_t Knn(const Eigen::Vector3f& query, size_t k, uint32_t* indices, float* sq_distances) const;
  // The nearest point closer than sqrt(max_sq_distance), if any: the same
  // point Knn(query, 1) finds, but the search never leaves that ball.
  bool NearestWithin(const Eigen::Vector3f& query, float max_sq_distance, uint32_t* index, float* sq_distance) const;
  // Whether any point lies within sqrt(max_sq_distance) (NearestWithin's
  // answer), stopping at the first one found.
  bool AnyWithin(const Eigen::Vector3f& query, float max_sq_distance) const;
  // Every point within radius_m (unordered); returns how many. `out` is
  // cleared first and keeps its capacity across calls.
  size_t Radius(const Eigen::Vector3f& query, float radius_m, std::vector<std::pair<uint32_t, float>>* out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cairn

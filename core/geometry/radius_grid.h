#pragma once
// Fixed-radius neighbour search on a grid of cubes at least one radius wide:
// every point within the radius of a query lies in the 3 x 3 x 3 cubes
// around it, and the three cubes of a column are one run of the sorted
// points. Finds the same points as KdTree3::Radius (the same squared
// distances, compared the same way) in another order, without a tree walk.
#include <Eigen/Core>
#include <cstdint>
#include <utility>
#include <vector>

namespace cairn {

class RadiusGrid {
 public:
  // Copies the points. radius_m > 0.
  RadiusGrid(const std::vector<Eigen::Vector3f>& points, float radius_m);
  // Every point strictly within the radius of `query`, as (index, squared
  // distance), unordered; returns how many. `out` is cleared first.
  size_t Radius(const Eigen::Vector3f& query, std::vector<std::pair<uint32_t, float>>* out) const;

 private:
  float r2_, inv_cell_ = 0;
  Eigen::Vector3f lo_;
  int64_t nx_ = 0, ny_ = 0, nz_ = 0;
  bool whole_ = false;  // one cube that every query scans (non-finite extent)
  std::vector<uint32_t> start_;  // cell c's points: [start_[c], start_[c + 1]) of the sorted arrays
  std::vector<float> x_, y_, z_;  // the points in cell order
  std::vector<uint32_t> index_;   // their indices in the input
};

}  // namespace cairn

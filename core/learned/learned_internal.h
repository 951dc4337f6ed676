#pragma once
// Helpers shared by the learned networks' translation units (not public API).
#include <Eigen/Core>
#include <cstddef>

#include "learned/learned_model.h"

namespace cairn {

// numpy.unique's order on keys: lexicographic (kx, ky, kz).
inline bool KeyLess(const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
  if (a.x() != b.x()) return a.x() < b.x();
  if (a.y() != b.y()) return a.y() < b.y();
  return a.z() < b.z();
}

// A cell's centre and radial frame (cos, sin of the centre's azimuth), in
// float64 as data.py computes them.
struct CellFrame {
  Eigen::Vector3d centre;
  double c = 1, s = 0;
};
CellFrame CellFrameOf(const Eigen::Vector3i& key, double voxel_m);

// The voxel edge to place a latent's cells with.
double LatentVoxel(const LearnedModel& model, const LatentCloud& latent);

// Cells with a full code of the model's size (0 for a latent of another dc).
size_t UsableCells(const LearnedModel& model, const LatentCloud& latent);

// dequantize() of `count` cells from `first`: dc x count.
Eigen::MatrixXf Dequantize(const LatentCloud& latent, size_t first, size_t count);

}  // namespace cairn

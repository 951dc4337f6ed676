#include "geometry/radius_grid.h"

#include <algorithm>
#include <cmath>

namespace cairn {
namespace {

constexpr int64_t kMaxCells = int64_t{1} << 21;  // 8 MB of cell starts at most

}  // namespace

RadiusGrid::RadiusGrid(const std::vector<Eigen::Vector3f>& points, float radius_m)
    : r2_(radius_m * radius_m) {
  const size_t n = points.size();
  if (n == 0 || !(radius_m > 0.f)) return;
  Eigen::Vector3f lo = points[0], hi = points[0];
  for (const auto& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  lo_ = lo;
  // A cube wider than the radius is still correct, just slower: widen it
  // until the grid fits in kMaxCells.
  Eigen::Vector3d extent = (hi - lo).cast<double>();
  if (!extent.allFinite()) {  // an extent past float's range: one cube, searched whole
    extent.setZero();
    whole_ = true;
  }
  // A hair wider than the radius, so that float rounding of a coordinate
  // near a cube's face never puts a neighbour two cubes away.
  double cell = radius_m * (1.0 + 1e-5);
  // Cubes along one axis; no axis may hold more than kMaxCells, which also
  // keeps the conversion and the product of three inside int64.
  auto along = [](double e, double c) { return static_cast<int64_t>(e / c) + 1; };
  auto cells = [&](double c) { return along(extent.x(), c) * along(extent.y(), c) * along(extent.z(), c); };
  while (extent.maxCoeff() / cell >= static_cast<double>(kMaxCells) || cells(cell) > kMaxCells) cell *= 1.5;
  inv_cell_ = static_cast<float>(1.0 / cell);
  nx_ = along(extent.x(), cell), ny_ = along(extent.y(), cell), nz_ = along(extent.z(), cell);
  auto coord = [&](float v, float l, int64_t m) -> int64_t {
    const float t = (v - l) * inv_cell_;
    if (!(t >= 0.f)) return 0;  // also NaN
    return t >= static_cast<float>(m - 1) ? m - 1 : static_cast<int64_t>(t);
  };
  // Counting sort by cell, z fastest: a column's cubes are consecutive.
  std::vector<uint32_t> key(n);
  start_.assign(static_cast<size_t>(nx_ * ny_ * nz_) + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    const auto& p = points[i];
    key[i] = static_cast<uint32_t>((coord(p.x(), lo.x(), nx_) * ny_ + coord(p.y(), lo.y(), ny_)) * nz_ +
                                   coord(p.z(), lo.z(), nz_));
    ++start_[key[i] + 1];
  }
  for (size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
  std::vector<uint32_t> fill(start_.begin(), start_.end() - 1);
  x_.resize(n), y_.resize(n), z_.resize(n), index_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t s = fill[key[i]]++;
    x_[s] = points[i].x(), y_[s] = points[i].y(), z_[s] = points[i].z();
    index_[s] = static_cast<uint32_t>(i);
  }
}

size_t RadiusGrid::Radius(const Eigen::Vector3f& q, std::vector<std::pair<uint32_t, float>>* out) const {
  out->clear();
  if (index_.empty()) return 0;
  // Unclamped cell of the query (it may lie outside the grid); floor, not
  // truncation, so that a query just below lo_ is cell -1.
  auto cell_of = [&](float v, float l) -> int64_t {
    const float t = std::floor((v - l) * inv_cell_);
    if (!(t > -2.f)) return -2;  // also NaN: no cell within reach
    return t < static_cast<float>(kMaxCells) ? static_cast<int64_t>(t) : kMaxCells;
  };
  const int64_t cx = whole_ ? 0 : cell_of(q.x(), lo_.x()), cy = whole_ ? 0 : cell_of(q.y(), lo_.y()),
                cz = whole_ ? 0 : cell_of(q.z(), lo_.z());
  const int64_t z0 = std::max<int64_t>(cz - 1, 0), z1 = std::min<int64_t>(cz + 1, nz_ - 1);
  if (z0 > z1) return 0;
  // Two passes: the candidate runs, then every candidate written and kept
  // when inside (no branch on the distance: about a third of the
  // candidates are, which a branch would mispredict).
  size_t runs[9][2], nruns = 0, total = 0;
  for (int64_t ix = std::max<int64_t>(cx - 1, 0); ix <= std::min<int64_t>(cx + 1, nx_ - 1); ++ix) {
    for (int64_t iy = std::max<int64_t>(cy - 1, 0); iy <= std::min<int64_t>(cy + 1, ny_ - 1); ++iy) {
      const int64_t column = (ix * ny_ + iy) * nz_;
      runs[nruns][0] = start_[static_cast<size_t>(column + z0)];
      runs[nruns][1] = start_[static_cast<size_t>(column + z1 + 1)];
      total += runs[nruns][1] - runs[nruns][0];
      ++nruns;
    }
  }
  out->resize(total);
  auto* o = out->data();
  size_t m = 0;
  for (size_t r = 0; r < nruns; ++r) {
    for (size_t s = runs[r][0]; s < runs[r][1]; ++s) {
      // nanoflann's L2_Simple_Adaptor sum, in its order: the same floats.
      const float dx = q.x() - x_[s], dy = q.y() - y_[s], dz = q.z() - z_[s];
      const float d2 = dx * dx + dy * dy + dz * dz;
      o[m] = {index_[s], d2};
      m += d2 < r2_;
    }
  }
  out->resize(m);
  return out->size();
}

}  // namespace cairn

#include "map/submap_builder.h"

#include <cmath>

#include "geometry/voxel.h"

namespace cairn {

SubmapBuilderConfig SubmapBuilderConfigFor(const PlatformProfile& platform, SubmapBuilderConfig base) {
  base.min_range_m = platform.min_range_m;
  return base;
}

std::vector<BuiltSubmap> SubmapBuilder::Add(const PointCloud& scan, const Pose& pose, int64_t time_ns) {
  // Travel is tracked apart from the buffer: the buffer may be empty right
  // after a submap is emitted.
  if (have_last_) travel_m_ += (pose.translation() - last_position_).norm();
  last_position_ = pose.translation();
  have_last_ = true;
  // Filter in the sensor frame first: range gate, then a voxel pass so the
  // look-ahead buffer stays small.
  PointCloud kept;
  kept.reserve(scan.size());
  const float r_min2 = config_.min_range_m * config_.min_range_m;
  const float r_max = config_.crop_radius_m + static_cast<float>(config_.window_m);
  for (size_t i = 0; i < scan.size(); ++i) {
    const float r2 = scan.xyz[i].squaredNorm();
    if (r2 >= r_min2 && r2 <= r_max * r_max) kept.push_back(scan.xyz[i], scan.intensity[i]);
  }
  scans_.push_back({travel_m_, pose, time_ns, VoxelDownsample(kept, config_.voxel_m)});
  return Emit(false);
}

std::vector<BuiltSubmap> SubmapBuilder::Finish() { return Emit(true); }

std::vector<BuiltSubmap> SubmapBuilder::Emit(bool final) {
  std::vector<BuiltSubmap> out;
  const double half = config_.window_m / 2;
  while (!scans_.empty()) {
    // The reference is the first scan at or past the next reference distance.
    size_t ref = 0;
    while (ref < scans_.size() && scans_[ref].travel_m < next_reference_m_) ++ref;
    if (ref == scans_.size()) break;
    if (!final && travel_m_ < scans_[ref].travel_m + half) break;  // still needs look-ahead
    out.push_back(Build(ref));
    out.back().sequence = sequence_++;
    // Targets sit at multiples of the spacing, so origins do not drift with
    // the scan rate and the same drive gives the same origins whatever the window.
    while (next_reference_m_ <= scans_[ref].travel_m) next_reference_m_ += config_.spacing_m;
    while (!scans_.empty() && scans_.front().travel_m < next_reference_m_ - half) scans_.pop_front();
  }
  return out;
}

BuiltSubmap SubmapBuilder::Build(size_t reference) const {
  const Scan& r = scans_[reference];
  const Pose to_ref = r.pose.inverse();
  const double half = config_.window_m / 2;
  const float crop2 = config_.crop_radius_m * config_.crop_radius_m;
  PointCloud merged;
  const Scan* first = nullptr;
  const Scan* last = nullptr;
  for (const Scan& s : scans_) {
    if (std::abs(s.travel_m - r.travel_m) > half) continue;
    if (!first) first = &s;
    last = &s;
    const Eigen::Isometry3f t = (to_ref * s.pose).cast<float>();
    for (size_t i = 0; i < s.cloud.size(); ++i) {
      const Eigen::Vector3f p = t * s.cloud.xyz[i];
      if (p.head<2>().squaredNorm() <= crop2) merged.push_back(p, s.cloud.intensity[i]);
    }
  }
  BuiltSubmap b;
  b.origin = r.pose;
  b.time_ns = r.time_ns;
  b.travel_m = r.travel_m;
  const Eigen::Vector3d chord = to_ref.linear() * (last->pose.translation() - first->pose.translation());
  if (chord.head<2>().norm() >= config_.min_travel_chord_m) b.travel_yaw_rad = std::atan2(chord.y(), chord.x());
  b.cloud = VoxelDownsample(merged, config_.voxel_m);
  for (size_t i = 0; i < r.cloud.size(); ++i)
    if (r.cloud.xyz[i].head<2>().squaredNorm() <= crop2)
      b.reference_scan.push_back(r.cloud.xyz[i], r.cloud.intensity[i]);
  return b;
}

}  // namespace cairn

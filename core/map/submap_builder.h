#pragma once
// Builds submaps from a stream of posed scans: one every `spacing_m` of
// travel, made of the scans within +-window_m/2 of travel around the
// reference scan, expressed in the reference scan's frame, cropped and
// voxel-downsampled. Deterministic: the same scans give the same submaps.
#include <cstdint>
#include <deque>
#include <vector>

#include "geometry/point_cloud.h"
#include "geometry/pose.h"
#include "map/platform.h"

namespace cairn {

struct SubmapBuilderConfig {
  double spacing_m = 5.0;           // travel between submap origins
  double window_m = 20.0;           // travel span of scans merged into one submap
  float crop_radius_m = 40.f;       // horizontal radius around the origin
  float voxel_m = 0.2f;             // output voxel size
  float min_range_m = 2.0f;         // drops returns from the vehicle itself
  double min_travel_chord_m = 1.0;  // shorter windows (standing still) get travel_yaw_rad 0
};

struct BuiltSubmap {
  uint64_t sequence = 0;           // 0, 1, 2, ... in travel order
  Pose origin = Pose::Identity();  // submap frame -> map frame (the reference scan's pose)
  int64_t time_ns = 0;             // time of the reference scan
  double travel_m = 0.0;           // distance travelled at the reference scan
  // Direction of travel in the submap frame [rad about z]: the chord from the
  // window's first scan to its last (parallel to the tangent at the
  // reference on an arc). 0 where the window spans under min_travel_chord_m.
  // The sensor's mounting yaw shows here (Boreas' LiDAR: about 47 degrees).
  double travel_yaw_rad = 0.0;
  PointCloud cloud;  // in the submap frame
  // The reference scan alone (range-gated and voxelized like every scan, in
  // the submap frame): what a vehicle's single scan at the origin holds.
  // Place recognition also describes it, so that a query scan meets its like.
  PointCloud reference_scan;
};

// The builder's defaults with the platform's own near-return radius: a
// session's submaps drop what its platform drops from its queries.
SubmapBuilderConfig SubmapBuilderConfigFor(const PlatformProfile& platform, SubmapBuilderConfig base = {});

class SubmapBuilder {
 public:
  explicit SubmapBuilder(const SubmapBuilderConfig& config = {}) : config_(config) {}

  // Adds one scan (points in the sensor frame, pose sensor -> map). Returns
  // the submaps completed by it, in order.
  std::vector<BuiltSubmap> Add(const PointCloud& scan, const Pose& pose, int64_t time_ns);
  // Completes the submaps still waiting for look-ahead scans at the end of a drive.
  std::vector<BuiltSubmap> Finish();

 private:
  struct Scan {
    double travel_m;
    Pose pose;
    int64_t time_ns;
    PointCloud cloud;  // sensor frame, pre-downsampled
  };
  BuiltSubmap Build(size_t reference) const;
  std::vector<BuiltSubmap> Emit(bool final);

  SubmapBuilderConfig config_;
  std::deque<Scan> scans_;
  double travel_m_ = 0.0;
  Eigen::Vector3d last_position_ = Eigen::Vector3d::Zero();
  bool have_last_ = false;
  double next_reference_m_ = 0.0;
  uint64_t sequence_ = 0;
};

}  // namespace cairn

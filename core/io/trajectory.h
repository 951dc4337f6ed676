#pragma once
// Trajectory files: KITTI poses.txt (see kitti.h), TUM groundtruth.txt and
// the Boreas Applanix CSV (applanix/lidar_poses.csv).
#include <cstdint>
#include <string>
#include <vector>

#include "common/result.h"
#include "geometry/pose.h"

namespace cairn {

struct StampedPose {
  int64_t time_ns = 0;
  Pose pose = Pose::Identity();
};

// TUM: "timestamp tx ty tz qx qy qz qw" per line, '#' comments allowed.
Result<std::vector<StampedPose>> ReadTumTrajectory(const std::string& path);
Status WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses);

// Boreas Applanix CSV: GPSTime(us), easting, northing, altitude, vel_e, vel_n,
// vel_u, roll, pitch, heading, ... Pose of the LiDAR frame in ENU, built as
// the dataset devkit does: T = [C | (e, n, alt)], C = Rx(-roll) Ry(-pitch)
// Rz(-heading).
// Translations are absolute (eastings ~6e5 m): subtract an origin before
// going to float.
Result<std::vector<StampedPose>> ReadBoreasCsv(const std::string& path);

}  // namespace cairn

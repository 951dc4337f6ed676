#pragma once
// KITTI odometry layout: velodyne/NNNNNN.bin (float32 x y z intensity),
// poses.txt (3x4 row-major per line), calib.txt.
#include <string>
#include <vector>

#include "common/result.h"
#include "geometry/point_cloud.h"
#include "geometry/pose.h"

namespace cairn {

struct KittiReadConfig {
  size_t max_points = 4'000'000;  // a scan larger than this is rejected as absurd
};

Result<PointCloud> ReadKittiBin(const std::string& path, const KittiReadConfig& config = {});
Status WriteKittiBin(const std::string& path, const PointCloud& cloud);

// One pose per non-empty line; errors name the file and line.
Result<std::vector<Pose>> ReadKittiPoses(const std::string& path);
Status WriteKittiPoses(const std::string& path, const std::vector<Pose>& poses);

// Scan file name for index i: "000042.bin".
std::string KittiScanName(size_t index);

}  // namespace cairn

namespace cairn {
// The velodyne -> camera transform "Tr" of a KITTI calib.txt. KITTI's
// poses.txt gives camera poses; LiDAR poses are Tr^-1 * P * Tr. Identity
// when the file has no Tr line (simulated data writes identity).
Result<Pose> ReadKittiCalibTr(const std::string& path);
// The colour camera "image_2" of a KITTI calib.txt: P2's intrinsics, and
// the camera's pose in the LiDAR frame (Tr^-1 with P2's baseline term).
struct KittiCamera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Pose camera_in_lidar = Pose::Identity();  // camera-frame points -> LiDAR frame
};
Result<KittiCamera> ReadKittiCamera(const std::string& calib_path);
// Scans and LiDAR poses of a KITTI odometry folder (velodyne/, poses.txt,
// optional calib.txt and times.txt).
struct KittiSequence {
  std::vector<std::string> scan_paths;
  std::vector<Pose> lidar_poses;  // one per scan
  std::vector<double> times_s;    // one per scan (0.1 s steps if times.txt is absent)
};
Result<KittiSequence> OpenKittiSequence(const std::string& dir);
}  // namespace cairn

#pragma once
// Clouds the service tests and benchmarks build from the real KITTI scans.
#include <Eigen/Geometry>
#include <string>

#include "common/result.h"
#include "geometry/point_cloud.h"
#include "map/submap_builder.h"

namespace cairn::testing {

// The cloud turned by yaw_rad about z and moved by t; `mirror` flips y
// first, which makes a decoy that shares no place with the original.
inline PointCloud TransformedCloud(const PointCloud& in, double yaw_rad, const Eigen::Vector3f& t,
                                   bool mirror = false) {
  const Eigen::Matrix3f r = Eigen::AngleAxisf(static_cast<float>(yaw_rad), Eigen::Vector3f::UnitZ()).toRotationMatrix();
  PointCloud out;
  out.reserve(in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    Eigen::Vector3f p = in.xyz[i];
    if (mirror) p.y() = -p.y();
    out.push_back(r * p + t, in.intensity[i]);
  }
  return out;
}

// The submap the mapping pipeline builds (crop 40 m, voxel 0.2 m) from one
// scan placed at the identity.
inline Result<PointCloud> SingleScanSubmap(const PointCloud& scan) {
  SubmapBuilder b;
  auto out = b.Add(scan, Pose::Identity(), 0);
  auto rest = b.Finish();
  out.insert(out.end(), rest.begin(), rest.end());
  if (out.size() != 1) return MakeError("submap builder made " + std::to_string(out.size()) + " submaps from one scan");
  return std::move(out[0].cloud);
}

}  // namespace cairn::testing

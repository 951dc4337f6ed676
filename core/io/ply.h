#pragma once
// PLY point clouds: ascii, binary_little_endian and binary_big_endian; the
// vertex element's x y z (float or double) and optional intensity.
#include <string>

#include "common/result.h"
#include <Eigen/Geometry>

#include "geometry/point_cloud.h"
#include "io/pcd.h"

namespace cairn {

Result<PointCloud> ReadPly(const std::string& path, const CloudReadConfig& config = {});
// Writes binary_little_endian with float x y z intensity.
Status WritePly(const std::string& path, const PointCloud& cloud);
// The cloud moved by `to_map` and written with double x y z (float
// intensity): map coordinates of real maps (UTM: 5e6 m) are beyond
// float32's centimetres.
Status WritePlyInFrame(const std::string& path, const PointCloud& cloud, const Eigen::Isometry3d& to_map);

// Dispatches on the extension: .bin (KITTI), .pcd, .ply.
Result<PointCloud> ReadPointCloud(const std::string& path, const CloudReadConfig& config = {});

}  // namespace cairn

#pragma once
// PLY point clouds: ascii, binary_little_endian and binary_big_endian; the
// vertex element's x y z (float or double) and optional intensity.
#include <string>

#include "common/result.h"
#include "geometry/point_cloud.h"
#include "io/pcd.h"

namespace cairn {

Result<PointCloud> ReadPly(const std::string& path, const CloudReadConfig& config = {});
// Writes binary_little_endian with float x y z intensity.
Status WritePly(const std::string& path, const PointCloud& cloud);

// Dispatches on the extension: .bin (KITTI), .pcd, .ply.
Result<PointCloud> ReadPointCloud(const std::string& path, const CloudReadConfig& config = {});

}  // namespace cairn

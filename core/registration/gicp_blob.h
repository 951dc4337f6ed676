#pragma once
// A prepared GICP cloud as a blob, so a submap's registration target is
// made once at ingest instead of at every cache miss of a query (Draco
// decode, voxel, k neighbours, eigenvectors: about 13 ms a submap). Only
// points and plane normals are kept: with the plane regularisation a
// covariance is determined by its normal (PlaneCovariance), and the
// kd-tree is rebuilt on load.
//
// Layout (little-endian): "RGC1", u32 point count, f32 voxel_m the cloud
// was prepared with, u32 size of the points blob, the points as a packed
// blob (EncodePacked, 2 cm, order kept), then per point its normal as two
// i16 of an octahedral map (x 1/32767; both -32768: no normal).
#include <string>
#include <string_view>

#include "common/result.h"
#include "registration/gicp.h"

namespace cairn {

// Fails only for points the packed codec cannot hold at 2 cm (far from the
// cloud's origin); a submap then goes without a stored target.
Result<std::string> SerializeGicpCloud(const GicpCloud& cloud, float voxel_m);
// Fails on a malformed blob, and when the blob was prepared with another
// voxel than `expected_voxel_m` (the caller then prepares from geometry).
Result<GicpCloud> DeserializeGicpCloud(std::string_view blob, float expected_voxel_m);

}  // namespace cairn

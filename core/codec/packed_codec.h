#pragma once
// Packed scan codec: points on a cubic grid whose step follows a maximum
// (Euclidean) error, in Morton order, as zig-zag deltas split into byte
// planes and compressed with zstd. It exists for query scans, which the
// server decodes on every request: about 13 ns a point against Draco's 75,
// for 7-10% more bytes. Submaps stay Draco (smaller, decoded rarely).
// Point order is not kept unless asked for (PackedEncodeConfig::keep_order).
//
// Blob layout (little-endian):
//   0  char[4]  magic "CRNP"
//   4  u16      version (1)
//   6  u16      flags (bit 0: intensity present)
//   8  u32      point count
//  12  u32      payload size in bytes
//  16  u32      CRC-32 (IEEE) of the payload
//  20  f32      max position error the payload was encoded for, metres
//  24  f32      grid step, metres (sqrt(3)/2 x step <= max error)
//  28  f32 x 3  grid origin, metres
//  40  f32 x 2  intensity range (lowest, highest)
//  48  ...      one zstd frame of 4 byte planes per axis (x, y, z: the
//               zig-zag coded difference of each point's grid index to
//               the previous point's), then one byte of intensity a point
#include <cstdint>
#include <string>
#include <string_view>

#include "common/result.h"
#include "geometry/point_cloud.h"

namespace cairn {

struct PackedEncodeConfig {
  double max_error_m = 0.01;  // bound on the 3D distance |decoded - original|, metres
  bool intensity = true;      // 8 bits over the cloud's own intensity range
  int zstd_level = 1;         // higher levels gain about 1% here and encode slower
  bool keep_order = false;    // true: points as given (a column that goes with them); false: Morton order, smaller
};

struct PackedDecodeConfig {
  uint32_t max_points = 5'000'000;  // refuse blobs that claim more
};

inline constexpr size_t kPackedHeaderBytes = 48;

Result<std::string> EncodePacked(const PointCloud& cloud, const PackedEncodeConfig& config = {});
Result<PointCloud> DecodePacked(std::string_view blob, const PackedDecodeConfig& config = {});

}  // namespace cairn

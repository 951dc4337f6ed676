#pragma once
// Draco geometry codec for submaps and scans: xyz + intensity, quantized so
// that no point moves more than a requested maximum (Euclidean) error. The
// quantization step is derived from that bound directly, not from the
// cloud's extent, so the bound holds for any cloud size.
//
// Blob layout (little-endian), so that a stored blob can be validated before
// Draco parses a byte of it:
//   0  char[4]  magic "CRND"
//   4  u16      version (1)
//   6  u16      flags (bit 0: intensity present)
//   8  u32      point count
//  12  u32      payload size in bytes
//  16  u32      CRC-32 (IEEE) of the payload
//  20  f32      max position error the payload was encoded for, metres
//  24  ...      Draco point cloud bitstream (decodable by any Draco 1.5 decoder)
#include <cstdint>
#include <string>
#include <string_view>

#include "common/result.h"
#include "geometry/point_cloud.h"

namespace cairn {

struct DracoEncodeConfig {
  double max_error_m = 0.01;  // bound on the 3D distance |decoded - original|, metres
  int intensity_bits = 8;     // quantization of intensity (0 drops intensity)
  int speed = 0;              // Draco speed 0 (best compression) .. 10 (fastest)
  bool keep_order = false;    // sequential coding keeps point order but costs bits
};

struct DracoDecodeConfig {
  uint32_t max_points = 5'000'000;  // refuse blobs that claim more
};

inline constexpr size_t kDracoHeaderBytes = 24;

Result<std::string> EncodeDraco(const PointCloud& cloud, const DracoEncodeConfig& config = {});
Result<PointCloud> DecodeDraco(std::string_view blob, const DracoDecodeConfig& config = {});

// Quantization bits Draco needs along `extent_m` for the requested error.
int DracoQuantizationBits(double extent_m, double max_error_m);

}  // namespace cairn

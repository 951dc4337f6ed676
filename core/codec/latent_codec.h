#pragma once
// Lossless storage of a learned latent cloud (learned/learned_model.h): the
// cell keys and their 8-bit codes, entropy coded by Draco. Keys go in as
// float positions quantized with a step of exactly one cell, so they come
// back as the same integers; codes go in as a GENERIC uint8 attribute with
// dc components (integers are never quantized). Draco's kd-tree coder does
// not keep point order, so the decoder re-sorts cells by key, which gives
// back the encoder's input exactly (EncodeCloud emits keys sorted).
//
// Blob layout (little-endian), like draco_codec.h's, so that a stored blob
// can be validated before Draco parses a byte of it:
//   0  char[4]  magic "CRNL"
//   4  u16      version (3; versions 1 and 2 still decode: no model field in
//               1, no travel yaw in 1 and 2, which then read as 0)
//   6  u16      dc (code bytes per cell)
//   8  u32      cell count
//  12  u32      payload size in bytes
//  16  u32      CRC-32 (IEEE) of the payload
//  20  f32      voxel_m
//  24  u32      model: fingerprint of the weights that made the codes (0: not recorded)
//  28  f32      travel_yaw_rad: direction of travel in the cloud's frame
//  32  ...      Draco point cloud bitstream (empty when there are no cells)
// Codes only mean something to the networks that made them, so readers
// compare `model` with their weights' fingerprint before using the codes.
#include <cstdint>
#include <string>

#include "common/result.h"
#include "learned/learned_model.h"

namespace cairn {

struct LatentEncodeConfig {
  // Defaults measured smallest on real latents (see EncodeLatentBlob):
  // kd-tree coding at Draco speed 0.
  int speed = 0;        // Draco speed 0 (best compression) .. 10 (fastest)
  bool kd_tree = true;  // false: sequential coding (keeps order, usually larger)
};

struct LatentDecodeConfig {
  uint32_t max_cells = 20'000'000;  // refuse blobs that claim more
};

inline constexpr size_t kLatentHeaderBytes = 32;  // version 3

// Keys must be strictly increasing lexicographically (as EncodeCloud makes
// them), |key| < 2^23 on every axis (exact in float), and dc in 1..127
// (Draco's component limit) unless the latent is empty.
Result<std::string> EncodeLatentBlob(const LatentCloud& latent, const LatentEncodeConfig& config = {});
Result<LatentCloud> DecodeLatentBlob(const std::string& blob, const LatentDecodeConfig& config = {});

}  // namespace cairn

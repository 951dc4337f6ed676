#include "codec/latent_codec.h"

#include <draco/compression/decode.h>
#include <draco/compression/expert_encode.h>
#include <draco/point_cloud/point_cloud_builder.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <string_view>

#include "codec/draco_internal.h"
#include "common/crc32.h"

namespace cairn {
namespace {

constexpr char kMagic[4] = {'C', 'R', 'N', 'L'};
constexpr uint16_t kVersion = 3;
constexpr size_t kV1HeaderBytes = 24;  // version 1: no model field
constexpr size_t kV2HeaderBytes = 28;  // version 2: no travel yaw
constexpr int kMaxDc = 127;            // Draco stores component counts as int8
// Keys within +-2^23 keep every key, the extent and the quantization range
// below 2^24, where float holds integers exactly.
constexpr int kMaxKey = 1 << 23;
// A decoded key farther than this from an integer means the quantization
// did not keep keys exact (it should be exact to the bit).
constexpr float kKeyTolerance = 1e-3f;


bool KeyLess(const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
  return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
}

Status CheckLatent(const LatentCloud& latent) {
  if (!(latent.voxel_m > 0) || !std::isfinite(latent.voxel_m))
    return MakeError("EncodeLatentBlob: voxel_m must be a positive finite number of metres");
  if (latent.code_bytes < 0 || latent.code_bytes > kMaxDc) return MakeError("EncodeLatentBlob: dc must be in 0..127");
  if (latent.keys.size() > UINT32_MAX) return MakeError("EncodeLatentBlob: too many cells for one blob");
  if (latent.codes.size() != latent.keys.size() * static_cast<size_t>(latent.code_bytes))
    return MakeError("EncodeLatentBlob: codes hold " + std::to_string(latent.codes.size()) +
                     " bytes, expected cells x dc = " + std::to_string(latent.keys.size()) + " x " +
                     std::to_string(latent.code_bytes));
  if (!std::isfinite(latent.travel_yaw_rad))
    return MakeError("EncodeLatentBlob: travel_yaw_rad must be a finite angle in radians");
  if (!latent.keys.empty() && latent.code_bytes == 0)
    return MakeError("EncodeLatentBlob: a non-empty latent needs dc >= 1 code bytes per cell");
  for (size_t i = 0; i < latent.keys.size(); ++i) {
    if ((latent.keys[i].array().abs() >= kMaxKey).any())
      return MakeError("EncodeLatentBlob: key " + std::to_string(i) +
                       " is 2^23 cells or more from the origin; encode clouds in a local frame");
    if (i > 0 && !KeyLess(latent.keys[i - 1], latent.keys[i]))
      return MakeError("EncodeLatentBlob: keys are not strictly increasing at cell " + std::to_string(i) +
                       " (sorted, unique, as EncodeCloud makes them); sort the cells with their codes first");
  }
  return Status::Ok();
}

// The Draco payload of a latent blob whose frame and layout were checked.
Result<LatentCloud> DecodeCells(std::string_view payload, uint32_t n, int dc, LatentCloud latent) {
  draco::DecoderBuffer buffer;
  buffer.Init(payload.data(), payload.size());
  draco::Decoder decoder;
  auto decoded = decoder.DecodePointCloudFromBuffer(&buffer);
  if (!decoded.ok())
    return MakeError(std::string("DecodeLatentBlob: Draco rejected the payload: ") + decoded.status().error_msg());
  const std::unique_ptr<draco::PointCloud> pc = std::move(decoded).value();
  if (pc->num_points() != n)
    return MakeError("DecodeLatentBlob: payload has " + std::to_string(pc->num_points()) + " cells, header says " +
                     std::to_string(n));
  const draco::PointAttribute* pos = pc->GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (!pos || pos->num_components() != 3) return MakeError("DecodeLatentBlob: payload lacks a 3-component position");
  const draco::PointAttribute* codes = pc->GetNamedAttribute(draco::GeometryAttribute::GENERIC);
  if (!codes || codes->num_components() != dc || codes->data_type() != draco::DT_UINT8)
    return MakeError("DecodeLatentBlob: payload lacks the uint8 code attribute with " + std::to_string(dc) +
                     " components the header names");

  std::vector<Eigen::Vector3i> keys(n);
  std::vector<uint8_t> raw(static_cast<size_t>(n) * dc);
  for (uint32_t i = 0; i < n; ++i) {
    const draco::PointIndex pi(i);
    Eigen::Vector3f p;
    if (!pos->ConvertValue<float, 3>(pos->mapped_index(pi), p.data()))
      return MakeError("DecodeLatentBlob: key of cell " + std::to_string(i) + " cannot be read");
    const Eigen::Vector3f r = p.array().round();
    if (!p.allFinite() || ((p - r).array().abs() > kKeyTolerance).any() || (r.array().abs() >= kMaxKey).any())
      return MakeError("DecodeLatentBlob: key of cell " + std::to_string(i) +
                       " did not decode to an integer; the position quantization is not lossless (encoder bug?)");
    keys[i] = r.cast<int>();
    // GetValue copies the attribute's raw bytes: dc uint8 codes.
    codes->GetValue(codes->mapped_index(pi), raw.data() + static_cast<size_t>(i) * dc);
  }

  // Kd-tree coding reorders cells: restore the lexicographic key order.
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return KeyLess(keys[a], keys[b]); });
  latent.keys.resize(n);
  latent.codes.resize(raw.size());
  for (uint32_t i = 0; i < n; ++i) {
    latent.keys[i] = keys[order[i]];
    std::memcpy(latent.codes.data() + static_cast<size_t>(i) * dc, raw.data() + static_cast<size_t>(order[i]) * dc,
                static_cast<size_t>(dc));
    if (i > 0 && !KeyLess(latent.keys[i - 1], latent.keys[i]))
      return MakeError("DecodeLatentBlob: two cells decoded to the same key; corrupt blob or lossy quantization");
  }
  return latent;
}

}  // namespace

Result<std::string> EncodeLatentBlob(const LatentCloud& latent, const LatentEncodeConfig& config) {
  if (auto st = CheckLatent(latent); !st) return MakeError(st.error());
  const uint32_t n = static_cast<uint32_t>(latent.keys.size());

  std::string payload;
  if (n > 0) {
    std::vector<Eigen::Vector3f> pos(n);
    Eigen::Vector3i lo = latent.keys[0], hi = latent.keys[0];
    for (uint32_t i = 0; i < n; ++i) {
      pos[i] = latent.keys[i].cast<float>();
      lo = lo.cwiseMin(latent.keys[i]);
      hi = hi.cwiseMax(latent.keys[i]);
    }
    draco::PointCloudBuilder builder;
    builder.Start(n);
    const int pos_att = builder.AddAttribute(draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32);
    builder.SetAttributeValuesForAllPoints(pos_att, pos.data(), sizeof(Eigen::Vector3f));
    const int code_att = builder.AddAttribute(draco::GeometryAttribute::GENERIC, static_cast<int8_t>(latent.code_bytes),
                                              draco::DT_UINT8);
    builder.SetAttributeValuesForAllPoints(code_att, latent.codes.data(), static_cast<int>(latent.code_bytes));
    std::unique_ptr<draco::PointCloud> pc = builder.Finalize(false);  // no dedup: every cell stays a point
    if (!pc) return MakeError("EncodeLatentBlob: Draco could not build the point cloud");

    // Quantization step of exactly one cell: range = 2^bits - 1 levels of 1,
    // so key - lo is quantized to itself (no rounding, no unused levels).
    const int extent = (hi - lo).maxCoeff();
    int bits = 1;
    while ((int64_t{1} << bits) - 1 < extent) ++bits;
    const float range = static_cast<float>((int64_t{1} << bits) - 1);
    const Eigen::Vector3f origin = lo.cast<float>();
    draco::ExpertEncoder enc(*pc);
    enc.SetAttributeExplicitQuantization(pos_att, bits, 3, origin.data(), range);
    auto encoded = codec_internal::EncodeWithDraco(enc, config.speed, config.kd_tree, "EncodeLatentBlob");
    if (!encoded) return MakeError(encoded.error());
    payload = std::move(encoded).value();
  }

  std::string blob(kLatentHeaderBytes, '\0');
  std::memcpy(blob.data(), kMagic, 4);
  PutAt<uint16_t>(&blob, 4, kVersion);
  PutAt<uint16_t>(&blob, 6, static_cast<uint16_t>(latent.code_bytes));
  PutAt<uint32_t>(&blob, 8, n);
  PutAt<uint32_t>(&blob, 12, static_cast<uint32_t>(payload.size()));
  PutAt<uint32_t>(&blob, 16, Crc32(payload));
  PutAt<float>(&blob, 20, latent.voxel_m);
  PutAt<uint32_t>(&blob, 24, latent.model);
  PutAt<float>(&blob, 28, latent.travel_yaw_rad);
  blob += payload;
  return blob;
}

Result<LatentCloud> DecodeLatentBlob(const std::string& blob, const LatentDecodeConfig& config) {
  if (blob.size() < kV1HeaderBytes)
    return MakeError("DecodeLatentBlob: blob is " + std::to_string(blob.size()) + " bytes, shorter than the " +
                     std::to_string(kV1HeaderBytes) + "-byte header; truncated?");
  if (std::memcmp(blob.data(), kMagic, 4) != 0)
    return MakeError("DecodeLatentBlob: bad magic at byte 0 (expected 'CRNL'); not a Cairn latent blob");
  const auto version = GetAt<uint16_t>(blob, 4);
  if (version < 1 || version > kVersion)
    return MakeError("DecodeLatentBlob: unsupported version " + std::to_string(version) + " (this build reads 1 to 3)");
  const size_t header = version == 1 ? kV1HeaderBytes : version == 2 ? kV2HeaderBytes : kLatentHeaderBytes;
  if (blob.size() < header)
    return MakeError("DecodeLatentBlob: blob is " + std::to_string(blob.size()) + " bytes, shorter than the " +
                     std::to_string(header) + "-byte header; truncated?");
  const int dc = GetAt<uint16_t>(blob, 6);
  const auto n = GetAt<uint32_t>(blob, 8);
  const auto size = GetAt<uint32_t>(blob, 12);
  if (blob.size() - header != size)
    return MakeError("DecodeLatentBlob: payload is " + std::to_string(blob.size() - header) +
                     " bytes but the header says " + std::to_string(size) + "; truncated or padded");
  const std::string_view payload = std::string_view(blob).substr(header);
  if (Crc32(payload) != GetAt<uint32_t>(blob, 16))
    return MakeError("DecodeLatentBlob: payload checksum mismatch; corrupt blob");
  if (n > config.max_cells)
    return MakeError("DecodeLatentBlob: blob claims " + std::to_string(n) + " cells, over the limit of " +
                     std::to_string(config.max_cells));
  LatentCloud latent;
  latent.voxel_m = GetAt<float>(blob, 20);
  latent.model = version == 1 ? 0 : GetAt<uint32_t>(blob, 24);
  latent.travel_yaw_rad = version < 3 ? 0.f : GetAt<float>(blob, 28);
  latent.code_bytes = dc;
  if (!(latent.voxel_m > 0) || !std::isfinite(latent.voxel_m) || dc > kMaxDc || (n > 0 && dc == 0) ||
      !std::isfinite(latent.travel_yaw_rad))
    return MakeError("DecodeLatentBlob: header has voxel_m " + std::to_string(latent.voxel_m) + ", dc " +
                     std::to_string(dc) + ", travel yaw " + std::to_string(latent.travel_yaw_rad) +
                     ", which no encoder writes; corrupt blob");
  if (n == 0) {
    if (size != 0) return MakeError("DecodeLatentBlob: header says no cells but carries a payload; corrupt blob");
    return latent;
  }

  // Draco sizes its buffers from counts inside the payload: check them
  // against the frame (bounded above) before it allocates anything.
  const codec_internal::DracoAttributeSpec layout[2] = {{draco::GeometryAttribute::POSITION, draco::DT_FLOAT32, 3},
                                                        {draco::GeometryAttribute::GENERIC, draco::DT_UINT8, dc}};
  if (auto st = codec_internal::CheckDracoLayout(payload, n, layout, "DecodeLatentBlob", "cells"); !st)
    return MakeError(st.error());
  return codec_internal::GuardAllocation(
      "DecodeLatentBlob", [&]() -> Result<LatentCloud> { return DecodeCells(payload, n, dc, std::move(latent)); });
}

}  // namespace cairn

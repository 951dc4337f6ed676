#include "codec/draco_codec.h"

#include <draco/compression/decode.h>
#include <draco/compression/expert_encode.h>
#include <draco/point_cloud/point_cloud_builder.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include "codec/draco_internal.h"
#include "common/crc32.h"

namespace cairn {
namespace {

constexpr char kMagic[4] = {'C', 'R', 'N', 'D'};
constexpr uint16_t kVersion = 1;
// Draco's quantizer rounds to the nearest step in float; keep a little margin
// below the requested bound for that rounding.
constexpr double kStepMargin = 0.98;

// Step of the cubic quantization grid whose worst case (half a step on every
// axis, i.e. sqrt(3)/2 steps) stays within the Euclidean bound.
double StepForError(double max_error_m) { return 2.0 * max_error_m / std::sqrt(3.0) * kStepMargin; }

using codec_internal::Get;
using codec_internal::Put;

}  // namespace

int DracoQuantizationBits(double extent_m, double max_error_m) {
  const double step = StepForError(max_error_m);
  const double levels = std::max(1.0, std::ceil(extent_m / step));
  return std::clamp(static_cast<int>(std::ceil(std::log2(levels + 1.0))), 1, 30);
}

Result<std::string> EncodeDraco(const PointCloud& cloud, const DracoEncodeConfig& config) {
  if (!cloud.consistent()) return MakeError("EncodeDraco: cloud columns have different lengths");
  if (!(config.max_error_m > 0) || !std::isfinite(config.max_error_m))
    return MakeError("EncodeDraco: max_error_m must be a positive finite number of metres");
  if (config.intensity_bits < 0 || config.intensity_bits > 16)
    return MakeError("EncodeDraco: intensity_bits must be in 0..16");
  if (cloud.size() > UINT32_MAX) return MakeError("EncodeDraco: too many points for one blob");
  const uint32_t n = static_cast<uint32_t>(cloud.size());
  const bool with_intensity = config.intensity_bits > 0;

  std::string payload;
  if (n > 0) {
    Eigen::Vector3f lo = cloud.xyz[0], hi = cloud.xyz[0];
    for (const auto& p : cloud.xyz) {
      if (!p.allFinite()) return MakeError("EncodeDraco: cloud has NaN/Inf coordinates");
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    float ilo = 0, ihi = 0;
    if (with_intensity) {
      const auto [mn, mx] = std::minmax_element(cloud.intensity.begin(), cloud.intensity.end());
      ilo = *mn;
      ihi = *mx;
      if (!std::isfinite(ilo) || !std::isfinite(ihi)) return MakeError("EncodeDraco: intensity has NaN/Inf");
    }

    draco::PointCloudBuilder builder;
    builder.Start(n);
    const int pos = builder.AddAttribute(draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32);
    builder.SetAttributeValuesForAllPoints(pos, cloud.xyz.data(), sizeof(Eigen::Vector3f));
    int inten = -1;
    if (with_intensity) {
      inten = builder.AddAttribute(draco::GeometryAttribute::GENERIC, 1, draco::DT_FLOAT32);
      builder.SetAttributeValuesForAllPoints(inten, cloud.intensity.data(), sizeof(float));
    }
    std::unique_ptr<draco::PointCloud> pc = builder.Finalize(false);
    if (!pc) return MakeError("EncodeDraco: Draco could not build the point cloud");

    // Explicit quantization: the step is set by the error bound, not by the
    // cloud's extent, so the bound holds for any cloud size.
    const double extent = std::max({double(hi.x() - lo.x()), double(hi.y() - lo.y()), double(hi.z() - lo.z())});
    const int bits = DracoQuantizationBits(extent, config.max_error_m);
    const double step = StepForError(config.max_error_m);
    const float range = static_cast<float>(std::max(step * ((1 << bits) - 1), extent));
    draco::ExpertEncoder enc(*pc);
    enc.SetAttributeExplicitQuantization(pos, bits, 3, lo.data(), range);
    if (with_intensity)
      enc.SetAttributeExplicitQuantization(inten, config.intensity_bits, 1, &ilo, std::max(ihi - ilo, 1e-6f));
    auto encoded = codec_internal::EncodeWithDraco(enc, config.speed, !config.keep_order, "EncodeDraco");
    if (!encoded) return MakeError(encoded.error());
    payload = std::move(encoded).value();
  }

  std::string blob(kDracoHeaderBytes, '\0');
  std::memcpy(blob.data(), kMagic, 4);
  Put<uint16_t>(&blob, 4, kVersion);
  Put<uint16_t>(&blob, 6, with_intensity ? 1 : 0);
  Put<uint32_t>(&blob, 8, n);
  Put<uint32_t>(&blob, 12, static_cast<uint32_t>(payload.size()));
  Put<uint32_t>(&blob, 16, Crc32(payload));
  Put<float>(&blob, 20, static_cast<float>(config.max_error_m));
  blob += payload;
  return blob;
}

Result<PointCloud> DecodeDraco(std::string_view blob, const DracoDecodeConfig& config) {
  if (blob.size() < kDracoHeaderBytes)
    return MakeError("DecodeDraco: blob is " + std::to_string(blob.size()) + " bytes, shorter than the " +
                     std::to_string(kDracoHeaderBytes) + "-byte header; truncated?");
  if (std::memcmp(blob.data(), kMagic, 4) != 0)
    return MakeError("DecodeDraco: bad magic at byte 0 (expected 'CRND'); not a Cairn Draco blob");
  const auto version = Get<uint16_t>(blob, 4);
  if (version != kVersion)
    return MakeError("DecodeDraco: unsupported version " + std::to_string(version) + " (this build reads 1)");
  const auto flags = Get<uint16_t>(blob, 6);
  const auto n = Get<uint32_t>(blob, 8);
  const auto size = Get<uint32_t>(blob, 12);
  if (n > config.max_points)
    return MakeError("DecodeDraco: blob claims " + std::to_string(n) + " points, over the limit of " +
                     std::to_string(config.max_points));
  if (blob.size() - kDracoHeaderBytes != size)
    return MakeError("DecodeDraco: payload is " + std::to_string(blob.size() - kDracoHeaderBytes) +
                     " bytes but the header says " + std::to_string(size) + "; truncated or padded");
  const std::string_view payload = blob.substr(kDracoHeaderBytes);
  if (Crc32(payload) != Get<uint32_t>(blob, 16)) return MakeError("DecodeDraco: payload checksum mismatch; corrupt blob");
  PointCloud cloud;
  if (n == 0) return cloud;

  draco::DecoderBuffer buffer;
  buffer.Init(payload.data(), payload.size());
  draco::Decoder decoder;
  auto decoded = decoder.DecodePointCloudFromBuffer(&buffer);
  if (!decoded.ok()) return MakeError(std::string("DecodeDraco: Draco rejected the payload: ") +
                                      decoded.status().error_msg());
  const std::unique_ptr<draco::PointCloud> pc = std::move(decoded).value();
  if (pc->num_points() != n)
    return MakeError("DecodeDraco: payload has " + std::to_string(pc->num_points()) + " points, header says " +
                     std::to_string(n));
  const draco::PointAttribute* pos = pc->GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (!pos || pos->num_components() != 3) return MakeError("DecodeDraco: payload lacks a 3-component position");
  const draco::PointAttribute* inten = nullptr;
  if (flags & 1) {
    inten = pc->GetNamedAttribute(draco::GeometryAttribute::GENERIC);
    if (!inten || inten->num_components() != 1)
      return MakeError("DecodeDraco: header says intensity is present but the payload lacks it");
  }
  cloud.xyz.resize(n);
  cloud.intensity.assign(n, 0.f);
  for (uint32_t i = 0; i < n; ++i) {
    const draco::PointIndex pi(i);
    if (!pos->ConvertValue<float, 3>(pos->mapped_index(pi), cloud.xyz[i].data()))
      return MakeError("DecodeDraco: position of point " + std::to_string(i) + " cannot be read");
    if (inten && !inten->ConvertValue<float, 1>(inten->mapped_index(pi), &cloud.intensity[i]))
      return MakeError("DecodeDraco: intensity of point " + std::to_string(i) + " cannot be read");
  }
  return cloud;
}

}  // namespace cairn

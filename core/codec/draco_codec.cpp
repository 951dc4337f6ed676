#include "codec/draco_codec.h"

#include <draco/attributes/attribute_quantization_transform.h>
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


constexpr double kHalfDiagonal = 0.8660254037844386;  // sqrt(3) / 2: worst case of rounding on 3 axes

// Draco's position quantizer, step for step (AttributeQuantizationTransform
// with Quantizer/Dequantizer, all in float), so the encoder can measure the
// error every point will have once decoded before it writes the bound.
struct Quantization {
  Eigen::Vector3f lo;
  float range;
  int bits;
  float Delta() const { return range / static_cast<float>((1u << bits) - 1); }
  float RoundTrip(float v, int axis) const {
    const float inverse_delta = static_cast<float>((1u << bits) - 1) / range;
    const float q = std::floor((v - lo[axis]) * inverse_delta + 0.5f);
    return q * Delta() + lo[axis];
  }
};

// The largest |decoded - original| of any point, or an error naming the
// first point over the bound.
Result<double> VerifyBound(const PointCloud& cloud, const Quantization& q, double max_error_m) {
  const double grid = kHalfDiagonal * q.Delta();
  if (grid > max_error_m)
    return MakeError("EncodeDraco: the cloud spans too much for a " + std::to_string(max_error_m) +
                     " m bound (30 quantization bits give a step of " + std::to_string(q.Delta()) +
                     " m); crop far outliers or split the cloud");
  double worst = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.xyz[i];
    const Eigen::Vector3f d(q.RoundTrip(p.x(), 0), q.RoundTrip(p.y(), 1), q.RoundTrip(p.z(), 2));
    const double e = (d.cast<double>() - p.cast<double>()).norm();
    if (!(e <= max_error_m))
      return MakeError("EncodeDraco: point " + std::to_string(i) + " would move " + std::to_string(e) +
                       " m, over the " + std::to_string(max_error_m) +
                       " m bound (float32 is too coarse at its coordinates); send clouds in a local frame and "
                       "carry the offset in the origin pose");
    worst = std::max(worst, e);
  }
  return worst;
}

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
    // The bound written into the frame must hold for every point: check it
    // with Draco's own arithmetic before encoding.
    if (auto v = VerifyBound(cloud, Quantization{lo, range, bits}, config.max_error_m); !v) return MakeError(v.error());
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
  PutAt<uint16_t>(&blob, 4, kVersion);
  PutAt<uint16_t>(&blob, 6, with_intensity ? 1 : 0);
  PutAt<uint32_t>(&blob, 8, n);
  PutAt<uint32_t>(&blob, 12, static_cast<uint32_t>(payload.size()));
  PutAt<uint32_t>(&blob, 16, Crc32(payload));
  PutAt<float>(&blob, 20, static_cast<float>(config.max_error_m));
  blob += payload;
  return blob;
}

Result<PointCloud> DecodeDraco(std::string_view blob, const DracoDecodeConfig& config) {
  if (blob.size() < kDracoHeaderBytes)
    return MakeError("DecodeDraco: blob is " + std::to_string(blob.size()) + " bytes, shorter than the " +
                     std::to_string(kDracoHeaderBytes) + "-byte header; truncated?");
  if (std::memcmp(blob.data(), kMagic, 4) != 0)
    return MakeError("DecodeDraco: bad magic at byte 0 (expected 'CRND'); not a Cairn Draco blob");
  const auto version = GetAt<uint16_t>(blob, 4);
  if (version != kVersion)
    return MakeError("DecodeDraco: unsupported version " + std::to_string(version) + " (this build reads 1)");
  const auto flags = GetAt<uint16_t>(blob, 6);
  const auto n = GetAt<uint32_t>(blob, 8);
  const auto size = GetAt<uint32_t>(blob, 12);
  if (n > config.max_points)
    return MakeError("DecodeDraco: blob claims " + std::to_string(n) + " points, over the limit of " +
                     std::to_string(config.max_points));
  if (blob.size() - kDracoHeaderBytes != size)
    return MakeError("DecodeDraco: payload is " + std::to_string(blob.size() - kDracoHeaderBytes) +
                     " bytes but the header says " + std::to_string(size) + "; truncated or padded");
  const std::string_view payload = blob.substr(kDracoHeaderBytes);
  if (Crc32(payload) != GetAt<uint32_t>(blob, 16))
    return MakeError("DecodeDraco: payload checksum mismatch; corrupt blob");
  PointCloud cloud;
  if (n == 0) return cloud;

  // Draco sizes its buffers from counts inside the payload: check them
  // against the frame (bounded above) before it allocates anything.
  const codec_internal::DracoAttributeSpec position{draco::GeometryAttribute::POSITION, draco::DT_FLOAT32, 3};
  const codec_internal::DracoAttributeSpec intensity{draco::GeometryAttribute::GENERIC, draco::DT_FLOAT32, 1};
  const codec_internal::DracoAttributeSpec layout[2] = {position, intensity};
  if (auto st =
          codec_internal::CheckDracoLayout(payload, n, std::span(layout, (flags & 1) ? 2 : 1), "DecodeDraco", "points");
      !st)
    return MakeError(st.error());

  return codec_internal::GuardAllocation("DecodeDraco", [&]() -> Result<PointCloud> {
    draco::DecoderBuffer buffer;
    buffer.Init(payload.data(), payload.size());
    draco::Decoder decoder;
    // Positions come back quantized with their grid, so the bound the frame
    // claims is checked against the step the payload really used.
    decoder.SetSkipAttributeTransform(draco::GeometryAttribute::POSITION);
    auto decoded = decoder.DecodePointCloudFromBuffer(&buffer);
    if (!decoded.ok())
      return MakeError(std::string("DecodeDraco: Draco rejected the payload: ") + decoded.status().error_msg());
    const std::unique_ptr<draco::PointCloud> pc = std::move(decoded).value();
    if (pc->num_points() != n)
      return MakeError("DecodeDraco: payload has " + std::to_string(pc->num_points()) + " points, header says " +
                       std::to_string(n));
    const draco::PointAttribute* pos = pc->GetNamedAttribute(draco::GeometryAttribute::POSITION);
    if (!pos || pos->num_components() != 3) return MakeError("DecodeDraco: payload lacks a 3-component position");
    draco::AttributeQuantizationTransform transform;
    if (!transform.InitFromAttribute(*pos) || transform.quantization_bits() < 1 || transform.quantization_bits() > 30 ||
        !(transform.range() > 0) || !std::isfinite(transform.range()))
      return MakeError("DecodeDraco: payload positions are not quantized as Cairn encodes them");
    Quantization q{Eigen::Vector3f(transform.min_value(0), transform.min_value(1), transform.min_value(2)),
                   transform.range(), transform.quantization_bits()};
    if (!q.lo.allFinite()) return MakeError("DecodeDraco: payload has a NaN or infinite quantization origin");
    const float claimed = GetAt<float>(blob, 20);
    const double grid = kHalfDiagonal * q.Delta();
    if (!(claimed > 0) || grid > static_cast<double>(claimed) * (1 + 1e-5))
      return MakeError("DecodeDraco: the frame claims a " + std::to_string(claimed) +
                       " m error bound but the payload's quantization step allows " + std::to_string(grid) +
                       " m; encode with EncodeDraco (codec/draco_codec.h) or write the true bound");
    const draco::PointAttribute* inten = nullptr;
    if (flags & 1) {
      inten = pc->GetNamedAttribute(draco::GeometryAttribute::GENERIC);
      if (!inten || inten->num_components() != 1)
        return MakeError("DecodeDraco: header says intensity is present but the payload lacks it");
    }
    const float delta = q.Delta();
    cloud.xyz.resize(n);
    cloud.intensity.assign(n, 0.f);
    for (uint32_t i = 0; i < n; ++i) {
      const draco::PointIndex pi(i);
      uint32_t quantized[3];
      if (!pos->ConvertValue<uint32_t, 3>(pos->mapped_index(pi), quantized))
        return MakeError("DecodeDraco: position of point " + std::to_string(i) + " cannot be read");
      for (int a = 0; a < 3; ++a) cloud.xyz[i][a] = static_cast<float>(quantized[a]) * delta + q.lo[a];
      if (inten && !inten->ConvertValue<float, 1>(inten->mapped_index(pi), &cloud.intensity[i]))
        return MakeError("DecodeDraco: intensity of point " + std::to_string(i) + " cannot be read");
    }
    return std::move(cloud);
  });
}

}  // namespace cairn

#include "codec/packed_codec.h"

#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

#include "common/bytes.h"
#include "common/crc32.h"

namespace cairn {
namespace {

constexpr char kMagic[4] = {'C', 'R', 'N', 'P'};
constexpr uint16_t kVersion = 1;
constexpr double kHalfDiagonal = 0.8660254037844386;  // sqrt(3) / 2: worst case of rounding on 3 axes
// Rounding in float may add a little to half a step: keep the step a little
// under the bound, as the Draco codec does.
constexpr double kStepMargin = 0.98;
// Morton order over cells of 16 grid steps: neighbours in space become
// neighbours in the stream, so the deltas are small.
constexpr int kCellShift = 4;


uint64_t Spread21(uint32_t v) {
  uint64_t x = v & 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffULL;
  x = (x | x << 16) & 0x1f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}

uint32_t ZigZag(int32_t d) { return (static_cast<uint32_t>(d) << 1) ^ static_cast<uint32_t>(d >> 31); }
int32_t UnZigZag(uint32_t z) { return static_cast<int32_t>(z >> 1) ^ -static_cast<int32_t>(z & 1); }

size_t PlaneBytes(uint32_t n, bool intensity) { return size_t(n) * (12 + (intensity ? 1 : 0)); }

}  // namespace

Result<std::string> EncodePacked(const PointCloud& cloud, const PackedEncodeConfig& config) {
  if (!cloud.consistent()) return MakeError("EncodePacked: cloud columns have different lengths");
  if (!(config.max_error_m > 0) || !std::isfinite(config.max_error_m))
    return MakeError("EncodePacked: max_error_m must be a positive finite number of metres");
  if (cloud.size() > UINT32_MAX / 16) return MakeError("EncodePacked: too many points for one blob");
  const uint32_t n = static_cast<uint32_t>(cloud.size());
  Eigen::Vector3f lo = Eigen::Vector3f::Zero();
  float ilo = 0, ihi = 0;
  if (n > 0) {
    lo = cloud.xyz[0];
    for (const auto& p : cloud.xyz) {
      if (!p.allFinite()) return MakeError("EncodePacked: cloud has NaN/Inf coordinates");
      lo = lo.cwiseMin(p);
    }
    if (config.intensity) {
      const auto [mn, mx] = std::minmax_element(cloud.intensity.begin(), cloud.intensity.end());
      ilo = *mn;
      ihi = *mx;
      if (!std::isfinite(ilo) || !std::isfinite(ihi)) return MakeError("EncodePacked: intensity has NaN/Inf");
    }
  }
  const float step = static_cast<float>(2.0 * config.max_error_m / std::sqrt(3.0) * kStepMargin);
  if (!(step > 0)) return MakeError("EncodePacked: max_error_m is too small for float32");

  // Grid indices, and the bound checked with the decoder's own arithmetic.
  std::vector<std::array<int32_t, 3>> q(n);
  for (uint32_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = cloud.xyz[i];
    Eigen::Vector3f back;
    for (int a = 0; a < 3; ++a) {
      const double g = std::floor(double(p[a] - lo[a]) / step + 0.5);
      if (g > double(INT32_MAX))
        return MakeError("EncodePacked: the cloud spans too much for a " + std::to_string(config.max_error_m) +
                         " m bound; crop far outliers or split the cloud");
      q[i][a] = static_cast<int32_t>(g);
      back[a] = lo[a] + static_cast<float>(q[i][a]) * step;
    }
    const double e = (back.cast<double>() - p.cast<double>()).norm();
    if (!(e <= config.max_error_m))
      return MakeError("EncodePacked: point " + std::to_string(i) + " would move " + std::to_string(e) +
                       " m, over the " + std::to_string(config.max_error_m) +
                       " m bound (float32 is too coarse at its coordinates); send clouds in the sensor frame");
  }
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  if (!config.keep_order) {
    std::vector<uint64_t> morton(n);
    for (uint32_t i = 0; i < n; ++i) {
      const auto c = [&](int a) { return static_cast<uint32_t>(q[i][a]) >> kCellShift; };
      morton[i] = Spread21(c(0)) | Spread21(c(1)) << 1 | Spread21(c(2)) << 2;
    }
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return morton[a] < morton[b]; });
  }

  std::string planes(PlaneBytes(n, config.intensity), '\0');
  auto* out = reinterpret_cast<uint8_t*>(planes.data());
  const float irange = ihi - ilo;
  int32_t prev[3] = {0, 0, 0};
  for (uint32_t j = 0; j < n; ++j) {
    const uint32_t i = order[j];
    for (int a = 0; a < 3; ++a) {
      // Two's-complement wrap-around is what the decoder undoes: indices are
      // non-negative and below 2^31, so every difference fits once wrapped.
      const int32_t d = static_cast<int32_t>(static_cast<uint32_t>(q[i][a]) - static_cast<uint32_t>(prev[a]));
      prev[a] = q[i][a];
      const uint32_t z = ZigZag(d);
      for (int b = 0; b < 4; ++b) out[(size_t(4 * a + b)) * n + j] = static_cast<uint8_t>(z >> (8 * b));
    }
    if (config.intensity) {
      const float t = irange > 0 ? (cloud.intensity[i] - ilo) / irange : 0.f;
      out[size_t(12) * n + j] = static_cast<uint8_t>(std::lround(std::clamp(t, 0.f, 1.f) * 255.f));
    }
  }
  std::string payload;
  if (n > 0) {
    payload.resize(ZSTD_compressBound(planes.size()));
    const size_t z = ZSTD_compress(payload.data(), payload.size(), planes.data(), planes.size(),
                                   std::clamp(config.zstd_level, 1, ZSTD_maxCLevel()));
    if (ZSTD_isError(z)) return MakeError(std::string("EncodePacked: zstd failed: ") + ZSTD_getErrorName(z));
    payload.resize(z);
  }
  std::string blob(kPackedHeaderBytes, '\0');
  std::memcpy(blob.data(), kMagic, 4);
  PutAt<uint16_t>(&blob, 4, kVersion);
  PutAt<uint16_t>(&blob, 6, config.intensity ? 1 : 0);
  PutAt<uint32_t>(&blob, 8, n);
  PutAt<uint32_t>(&blob, 12, static_cast<uint32_t>(payload.size()));
  PutAt<uint32_t>(&blob, 16, Crc32(payload));
  PutAt<float>(&blob, 20, static_cast<float>(config.max_error_m));
  PutAt<float>(&blob, 24, step);
  for (int a = 0; a < 3; ++a) PutAt<float>(&blob, 28 + 4 * a, lo[a]);
  PutAt<float>(&blob, 40, ilo);
  PutAt<float>(&blob, 44, ihi);
  blob += payload;
  return blob;
}

Result<PointCloud> DecodePacked(std::string_view blob, const PackedDecodeConfig& config) {
  if (blob.size() < kPackedHeaderBytes)
    return MakeError("DecodePacked: blob is " + std::to_string(blob.size()) + " bytes, shorter than the " +
                     std::to_string(kPackedHeaderBytes) + "-byte header; truncated?");
  if (std::memcmp(blob.data(), kMagic, 4) != 0)
    return MakeError("DecodePacked: bad magic at byte 0 (expected 'CRNP'); not a Cairn packed blob");
  const auto version = GetAt<uint16_t>(blob, 4);
  if (version != kVersion)
    return MakeError("DecodePacked: unsupported version " + std::to_string(version) + " (this build reads 1)");
  const auto flags = GetAt<uint16_t>(blob, 6);
  if (flags & ~1u) return MakeError("DecodePacked: unknown flags " + std::to_string(flags) + " (only bit 0 is defined)");
  const bool intensity = flags & 1;
  const auto n = GetAt<uint32_t>(blob, 8);
  const auto size = GetAt<uint32_t>(blob, 12);
  if (n > config.max_points)
    return MakeError("DecodePacked: blob claims " + std::to_string(n) + " points, over the limit of " +
                     std::to_string(config.max_points));
  if (blob.size() - kPackedHeaderBytes != size)
    return MakeError("DecodePacked: payload is " + std::to_string(blob.size() - kPackedHeaderBytes) +
                     " bytes but the header says " + std::to_string(size) + "; truncated or padded");
  const std::string_view payload = blob.substr(kPackedHeaderBytes);
  if (Crc32(payload) != GetAt<uint32_t>(blob, 16)) return MakeError("DecodePacked: payload checksum mismatch; corrupt blob");
  const float max_error = GetAt<float>(blob, 20), step = GetAt<float>(blob, 24);
  Eigen::Vector3f lo;
  for (int a = 0; a < 3; ++a) lo[a] = GetAt<float>(blob, 28 + 4 * a);
  const float ilo = GetAt<float>(blob, 40), ihi = GetAt<float>(blob, 44);
  if (!(std::isfinite(max_error) && max_error > 0 && std::isfinite(step) && step > 0 && lo.allFinite() &&
        std::isfinite(ilo) && std::isfinite(ihi) && std::isfinite(ihi - ilo)))
    return MakeError("DecodePacked: the header's error bound, step, origin or intensity range is not finite and positive");
  if (kHalfDiagonal * step > double(max_error) * (1 + 1e-6))
    return MakeError("DecodePacked: the grid step " + std::to_string(step) + " m cannot hold the claimed " +
                     std::to_string(max_error) + " m error bound");
  PointCloud cloud;
  if (n == 0) {
    if (size != 0) return MakeError("DecodePacked: a blob of 0 points carries a payload");
    return cloud;
  }
  const size_t expected = PlaneBytes(n, intensity);
  const unsigned long long content = ZSTD_getFrameContentSize(payload.data(), payload.size());
  if (content != expected)
    return MakeError("DecodePacked: the zstd frame holds " +
                     (content == ZSTD_CONTENTSIZE_UNKNOWN || content == ZSTD_CONTENTSIZE_ERROR
                          ? std::string("an unknown size")
                          : std::to_string(content) + " bytes") +
                     ", not the " + std::to_string(expected) + " that " + std::to_string(n) + " points need");
  std::string planes(expected, '\0');
  const size_t got = ZSTD_decompress(planes.data(), planes.size(), payload.data(), payload.size());
  if (ZSTD_isError(got)) return MakeError(std::string("DecodePacked: zstd: ") + ZSTD_getErrorName(got));
  if (got != expected) return MakeError("DecodePacked: the zstd frame ended early; corrupt blob");
  const auto* in = reinterpret_cast<const uint8_t*>(planes.data());
  cloud.xyz.resize(n);
  cloud.intensity.assign(n, 0.f);
  for (int a = 0; a < 3; ++a) {
    const uint8_t* b0 = in + size_t(4 * a) * n;
    const uint8_t* b1 = b0 + n;
    const uint8_t* b2 = b1 + n;
    const uint8_t* b3 = b2 + n;
    uint32_t g = 0;
    for (uint32_t j = 0; j < n; ++j) {
      const uint32_t z = uint32_t(b0[j]) | uint32_t(b1[j]) << 8 | uint32_t(b2[j]) << 16 | uint32_t(b3[j]) << 24;
      g += static_cast<uint32_t>(UnZigZag(z));  // wraps as the encoder's difference did
      cloud.xyz[j][a] = lo[a] + static_cast<float>(static_cast<int32_t>(g)) * step;
    }
  }
  if (intensity) {
    const uint8_t* iv = in + size_t(12) * n;
    const float scale = (ihi - ilo) / 255.f;
    for (uint32_t j = 0; j < n; ++j) cloud.intensity[j] = ilo + float(iv[j]) * scale;
  }
  for (const auto& p : cloud.xyz)
    if (!p.allFinite()) return MakeError("DecodePacked: a point decodes to Inf; corrupt blob");
  return cloud;
}

}  // namespace cairn

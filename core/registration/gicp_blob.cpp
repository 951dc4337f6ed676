#include "registration/gicp_blob.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>

#include "codec/packed_codec.h"
#include "common/bytes.h"

namespace cairn {
namespace {

constexpr char kMagic[4] = {'R', 'G', 'C', '1'};
constexpr size_t kHeader = 16;
// Far below the 0.8 m voxels and the 0.5 m inlier distance registration works at.
constexpr double kPointError = 0.02;


// Octahedral unit vectors in two i16 (about 0.005 degrees; Cigolle et al.
// 2014); (-32768, -32768): no normal.
constexpr int16_t kNoNormal = INT16_MIN;
float SignNotZero(float v) { return v >= 0.f ? 1.f : -1.f; }

void PutNormal(std::string* out, size_t at, const Eigen::Vector3f& n) {
  int16_t q[2] = {kNoNormal, kNoNormal};
  const float l1 = std::abs(n.x()) + std::abs(n.y()) + std::abs(n.z());
  if (l1 > 0.5f) {
    float x = n.x() / l1, y = n.y() / l1;
    if (n.z() < 0.f) {
      const float fx = (1.f - std::abs(y)) * SignNotZero(x), fy = (1.f - std::abs(x)) * SignNotZero(y);
      x = fx;
      y = fy;
    }
    q[0] = static_cast<int16_t>(std::lround(std::clamp(x, -1.f, 1.f) * 32767.f));
    q[1] = static_cast<int16_t>(std::lround(std::clamp(y, -1.f, 1.f) * 32767.f));
  }
  std::memcpy(out->data() + at, q, 4);
}

Eigen::Vector3f GetNormal(std::string_view in, size_t at) {
  const auto qx = GetAt<int16_t>(in, at), qy = GetAt<int16_t>(in, at + 2);
  if (qx == kNoNormal && qy == kNoNormal) return Eigen::Vector3f::Zero();
  float x = qx / 32767.f, y = qy / 32767.f;
  const float z = 1.f - std::abs(x) - std::abs(y);
  if (z < 0.f) {
    const float fx = (1.f - std::abs(y)) * SignNotZero(x), fy = (1.f - std::abs(x)) * SignNotZero(y);
    x = fx;
    y = fy;
  }
  return Eigen::Vector3f(x, y, z).normalized();
}

}  // namespace

Result<std::string> SerializeGicpCloud(const GicpCloud& cloud, float voxel_m) {
  PointCloud pts;
  pts.xyz = cloud.points;
  pts.intensity.assign(pts.xyz.size(), 0.f);
  PackedEncodeConfig codec;
  codec.max_error_m = kPointError;
  codec.intensity = false;
  codec.keep_order = true;  // the normals follow the points
  auto packed = EncodePacked(pts, codec);
  if (!packed) return MakeError("registration cloud: " + packed.error());
  const uint32_t n = static_cast<uint32_t>(cloud.points.size());
  std::string out(kHeader, '\0');
  std::memcpy(out.data(), kMagic, 4);
  PutAt<uint32_t>(&out, 4, n);
  PutAt<float>(&out, 8, voxel_m);
  PutAt<uint32_t>(&out, 12, static_cast<uint32_t>(packed->size()));
  out += *packed;
  const size_t at = out.size();
  out.resize(at + size_t(n) * 4);
  for (uint32_t i = 0; i < n; ++i)
    PutNormal(&out, at + size_t(i) * 4, i < cloud.normals.size() ? cloud.normals[i] : Eigen::Vector3f::Zero());
  return out;
}

Result<GicpCloud> DeserializeGicpCloud(std::string_view blob, float expected_voxel_m) {
  if (blob.size() < kHeader || std::memcmp(blob.data(), kMagic, 4) != 0)
    return MakeError("registration cloud: not an RGC1 blob");
  const auto n = GetAt<uint32_t>(blob, 4);
  const auto voxel = GetAt<float>(blob, 8);
  const auto packed_size = GetAt<uint32_t>(blob, 12);
  if (voxel != expected_voxel_m)
    return MakeError("registration cloud: prepared at " + std::to_string(voxel) + " m voxels, not the configured " +
                     std::to_string(expected_voxel_m));
  if (packed_size > blob.size() - kHeader || (blob.size() - kHeader - packed_size) != size_t(n) * 4)
    return MakeError("registration cloud: sizes do not add up; corrupt blob");
  PackedDecodeConfig limits;
  limits.max_points = n;
  auto pts = DecodePacked(blob.substr(kHeader, packed_size), limits);
  if (!pts) return MakeError("registration cloud: " + pts.error());
  if (pts->size() != n) return MakeError("registration cloud: point count differs from the header; corrupt blob");
  GicpCloud out;
  out.points = std::move(pts->xyz);
  out.normals.resize(n);
  out.covariances.resize(n);
  const size_t at = kHeader + packed_size;
  for (uint32_t i = 0; i < n; ++i) {
    out.normals[i] = GetNormal(blob, at + size_t(i) * 4);
    out.covariances[i] = PlaneCovariance(out.normals[i]);
  }
  out.tree = std::make_unique<KdTree3>(out.points);
  return out;
}

}  // namespace cairn

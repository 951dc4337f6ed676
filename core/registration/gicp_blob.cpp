#include "registration/gicp_blob.h"

#include <cmath>
#include <cstring>

#include "codec/packed_codec.h"

namespace cairn {
namespace {

constexpr char kMagic[4] = {'R', 'G', 'C', '1'};
constexpr size_t kHeader = 16;
// Far below the 0.8 m voxels and the 0.5 m inlier distance registration works at.
constexpr double kPointError = 0.02;

template <class T>
void Put(std::string* out, size_t at, T v) {
  std::memcpy(out->data() + at, &v, sizeof v);
}
template <class T>
T Get(std::string_view in, size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof v);
  return v;
}

}  // namespace

std::string SerializeGicpCloud(const GicpCloud& cloud, float voxel_m) {
  PointCloud pts;
  pts.xyz = cloud.points;
  pts.intensity.assign(pts.xyz.size(), 0.f);
  PackedEncodeConfig codec;
  codec.max_error_m = kPointError;
  codec.intensity = false;
  codec.keep_order = true;  // the normals follow the points
  auto packed = EncodePacked(pts, codec);
  if (!packed) return {};  // a prepared cloud is finite and local; an empty blob reads as absent
  const uint32_t n = static_cast<uint32_t>(cloud.points.size());
  std::string out(kHeader, '\0');
  std::memcpy(out.data(), kMagic, 4);
  Put<uint32_t>(&out, 4, n);
  Put<float>(&out, 8, voxel_m);
  Put<uint32_t>(&out, 12, static_cast<uint32_t>(packed->size()));
  out += *packed;
  const size_t at = out.size();
  out.resize(at + size_t(n) * 6);
  for (uint32_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      const float v = i < cloud.normals.size() ? cloud.normals[i][a] : 0.f;
      Put<int16_t>(&out, at + (size_t(i) * 3 + a) * 2, static_cast<int16_t>(std::lround(std::clamp(v, -1.f, 1.f) * 32767.f)));
    }
  return out;
}

Result<GicpCloud> DeserializeGicpCloud(std::string_view blob, float expected_voxel_m) {
  if (blob.size() < kHeader || std::memcmp(blob.data(), kMagic, 4) != 0)
    return MakeError("registration cloud: not an RGC1 blob");
  const auto n = Get<uint32_t>(blob, 4);
  const auto voxel = Get<float>(blob, 8);
  const auto packed_size = Get<uint32_t>(blob, 12);
  if (voxel != expected_voxel_m)
    return MakeError("registration cloud: prepared at " + std::to_string(voxel) + " m voxels, not the configured " +
                     std::to_string(expected_voxel_m));
  if (packed_size > blob.size() - kHeader || (blob.size() - kHeader - packed_size) != size_t(n) * 6)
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
    Eigen::Vector3f v;
    for (int a = 0; a < 3; ++a) v[a] = float(Get<int16_t>(blob, at + (size_t(i) * 3 + a) * 2)) / 32767.f;
    const float norm = v.norm();
    out.normals[i] = norm > 0.5f ? Eigen::Vector3f(v / norm) : Eigen::Vector3f::Zero();
    out.covariances[i] = PlaneCovariance(out.normals[i]);
  }
  out.tree = std::make_unique<KdTree3>(out.points);
  return out;
}

}  // namespace cairn

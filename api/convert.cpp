#include "api/convert.h"

#include "codec/latent_codec.h"

#include <bit>
#include <cmath>
#include <cstring>

namespace cairn::api {
namespace {

static_assert(std::endian::native == std::endian::little, "raw clouds are packed little-endian; add byte swapping");

bool Finite(double v) { return std::isfinite(v); }

bool IdByte(unsigned char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
         c == '-' || c == ':';
}

Status CheckCoordinates(const PointCloud& cloud, double max_m, const std::string& field) {
  for (size_t i = 0; i < cloud.size(); ++i)
    if ((cloud.xyz[i].array().abs() > max_m).any())
      return MakeError(field + ": point " + std::to_string(i) + " lies more than " + std::to_string(max_m) +
                       " m from the cloud's origin (max_coordinate_m); send clouds in a local frame and carry the "
                       "offset in the pose");
  return Status::Ok();
}

}  // namespace

Status CheckId(const std::string& id, const std::string& field) {
  if (id.empty()) return MakeError(field + " is empty");
  if (id.size() > kMaxIdBytes)
    return MakeError(field + " is " + std::to_string(id.size()) + " bytes, over the limit of " +
                     std::to_string(kMaxIdBytes));
  size_t segment = 0;  // start of the current segment
  for (size_t i = 0; i <= id.size(); ++i) {
    if (i == id.size() || id[i] == '/') {
      const std::string_view seg(id.data() + segment, i - segment);
      if (seg.empty() || seg == "." || seg == "..")
        return MakeError(field + " has an empty, '.' or '..' segment at byte " + std::to_string(segment) +
                         " (ids are segments of [A-Za-z0-9._:-] joined by '/')");
      segment = i + 1;
    } else if (!IdByte(static_cast<unsigned char>(id[i]))) {
      return MakeError(field + " has byte 0x" +
                       [](unsigned char c) {
                         static constexpr char kHex[] = "0123456789abcdef";
                         return std::string{kHex[c >> 4], kHex[c & 15]};
                       }(static_cast<unsigned char>(id[i])) +
                       " at offset " + std::to_string(i) + "; ids are segments of [A-Za-z0-9._:-] joined by '/'");
    }
  }
  return Status::Ok();
}

v1::Pose FromPose(const Pose& pose) {
  v1::Pose out;
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Quaterniond q(pose.linear());
  out.mutable_translation_m()->set_x(t.x());
  out.mutable_translation_m()->set_y(t.y());
  out.mutable_translation_m()->set_z(t.z());
  out.mutable_rotation()->set_x(q.x());
  out.mutable_rotation()->set_y(q.y());
  out.mutable_rotation()->set_z(q.z());
  out.mutable_rotation()->set_w(q.w());
  return out;
}

Result<Pose> ToPose(const v1::Pose& pose, const std::string& field, double max_translation_m) {
  if (!pose.has_translation_m()) return MakeError(field + ".translation_m is missing");
  if (!pose.has_rotation()) return MakeError(field + ".rotation is missing");
  const auto& t = pose.translation_m();
  const auto& r = pose.rotation();
  if (!Finite(t.x()) || !Finite(t.y()) || !Finite(t.z()))
    return MakeError(field + ".translation_m has a NaN or infinite component");
  if (std::abs(t.x()) > max_translation_m || std::abs(t.y()) > max_translation_m || std::abs(t.z()) > max_translation_m)
    return MakeError(field + ".translation_m is more than " + std::to_string(max_translation_m) +
                     " m from the map origin on some axis (max_translation_m)");
  if (!Finite(r.x()) || !Finite(r.y()) || !Finite(r.z()) || !Finite(r.w()))
    return MakeError(field + ".rotation has a NaN or infinite component");
  Eigen::Quaterniond q(r.w(), r.x(), r.y(), r.z());
  const double norm = q.norm();
  if (std::abs(norm - 1.0) > kQuaternionNormTolerance)
    return MakeError(field + ".rotation is not a unit quaternion (norm " + std::to_string(norm) + ")");
  q.normalize();
  return PoseFromQuaternion(q, Eigen::Vector3d(t.x(), t.y(), t.z()));
}

v1::RawPoints PackRaw(const PointCloud& cloud) {
  v1::RawPoints out;
  out.set_point_count(static_cast<uint32_t>(cloud.size()));
  std::string bytes(cloud.size() * kRawBytesPerPoint, '\0');
  char* p = bytes.data();
  for (size_t i = 0; i < cloud.size(); ++i, p += kRawBytesPerPoint) {
    const float v[4] = {cloud.xyz[i].x(), cloud.xyz[i].y(), cloud.xyz[i].z(),
                        i < cloud.intensity.size() ? cloud.intensity[i] : 0.f};
    std::memcpy(p, v, sizeof v);
  }
  out.set_xyzi_f32le(std::move(bytes));
  return out;
}

Result<PointCloud> UnpackRaw(const v1::RawPoints& raw, const WireLimits& limits, const std::string& field) {
  const uint32_t max_points = limits.max_points;
  const uint64_t n = raw.point_count();
  if (n > max_points)
    return MakeError(field + ".point_count is " + std::to_string(n) + ", over the limit of " +
                     std::to_string(max_points));
  if (raw.xyzi_f32le().size() != n * kRawBytesPerPoint)
    return MakeError(field + ".xyzi_f32le is " + std::to_string(raw.xyzi_f32le().size()) + " bytes; point_count " +
                     std::to_string(n) + " needs " + std::to_string(n * kRawBytesPerPoint));
  PointCloud cloud;
  cloud.reserve(n);
  const char* p = raw.xyzi_f32le().data();
  for (uint64_t i = 0; i < n; ++i, p += kRawBytesPerPoint) {
    float v[4];
    std::memcpy(v, p, sizeof v);
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]) || !std::isfinite(v[3]))
      return MakeError(field + ": point " + std::to_string(i) + " has a NaN or infinite value");
    if (std::abs(v[0]) > limits.max_coordinate_m || std::abs(v[1]) > limits.max_coordinate_m ||
        std::abs(v[2]) > limits.max_coordinate_m)
      return MakeError(field + ": point " + std::to_string(i) + " lies more than " +
                       std::to_string(limits.max_coordinate_m) +
                       " m from the cloud's origin (max_coordinate_m); send clouds in a local frame and carry the "
                       "offset in the pose");
    cloud.push_back(Eigen::Vector3f(v[0], v[1], v[2]), v[3]);
  }
  return cloud;
}

Result<PointCloud> DecodeCloud(const v1::PointCloud& cloud, uint32_t max_points, const std::string& field) {
  WireLimits limits;
  limits.max_points = max_points;
  return DecodeCloud(cloud, limits, field);
}

Result<PointCloud> DecodeCloud(const v1::PointCloud& cloud, const WireLimits& limits, const std::string& field) {
  switch (cloud.encoding_case()) {
    case v1::PointCloud::kRaw: return UnpackRaw(cloud.raw(), limits, field + ".raw");
    case v1::PointCloud::kDraco: {
      DracoDecodeConfig config;
      config.max_points = limits.max_points;
      auto decoded = DecodeDraco(cloud.draco().blob(), config);
      if (!decoded) return MakeError(field + ".draco.blob: " + decoded.error());
      if (auto st = CheckCoordinates(*decoded, limits.max_coordinate_m, field + ".draco.blob"); !st)
        return MakeError(st.error());
      return decoded;
    }
    case v1::PointCloud::kPacked: {
      PackedDecodeConfig config;
      config.max_points = limits.max_points;
      auto decoded = DecodePacked(cloud.packed().blob(), config);
      if (!decoded) return MakeError(field + ".packed.blob: " + decoded.error());
      if (auto st = CheckCoordinates(*decoded, limits.max_coordinate_m, field + ".packed.blob"); !st)
        return MakeError(st.error());
      return decoded;
    }
    case v1::PointCloud::ENCODING_NOT_SET: break;
  }
  return MakeError(field + " is missing (set raw, draco or packed)");
}

v1::PointCloud RawCloud(const PointCloud& cloud) {
  v1::PointCloud out;
  *out.mutable_raw() = PackRaw(cloud);
  return out;
}

Result<v1::PointCloud> DracoCloud(const PointCloud& cloud, const DracoEncodeConfig& config) {
  auto blob = EncodeDraco(cloud, config);
  if (!blob) return MakeError(blob.error());
  v1::PointCloud out;
  out.mutable_draco()->set_blob(std::move(blob).value());
  return out;
}

Result<v1::PointCloud> PackedCloud(const PointCloud& cloud, const PackedEncodeConfig& config) {
  auto blob = EncodePacked(cloud, config);
  if (!blob) return MakeError(blob.error());
  v1::PointCloud out;
  out.mutable_packed()->set_blob(std::move(blob).value());
  return out;
}

v1::Box FromAabb(const Aabb& box) {
  v1::Box out;
  out.mutable_min_m()->set_x(box.min.x());
  out.mutable_min_m()->set_y(box.min.y());
  out.mutable_min_m()->set_z(box.min.z());
  out.mutable_max_m()->set_x(box.max.x());
  out.mutable_max_m()->set_y(box.max.y());
  out.mutable_max_m()->set_z(box.max.z());
  return out;
}

v1::Session FromSession(const Session& s) {
  v1::Session out;
  out.set_id(s.id);
  out.set_name(s.name);
  out.set_sensor(s.sensor);
  out.set_state(s.state == SessionState::kCommitted ? v1::SESSION_STATE_COMMITTED : v1::SESSION_STATE_OPEN);
  out.set_created_ns(s.created_ns);
  return out;
}

Result<v1::LearnedFeatures> EncodeLatentQuery(const LearnedModel& model, const PointCloud& scan,
                                              const QueryCloudConfig& config) {
  const PreparedQueryCloud q = PrepareQueryCloud(scan, config);
  auto blob = EncodeLatentBlob(EncodeCloud(model, q.disc).latent);
  if (!blob) return MakeError(blob.error());
  return LatentFeatures(std::move(blob).value(), q.leveling);
}

Result<v1::LearnedFeatures> EncodeLatentSubmap(const LearnedModel& model, const PointCloud& submap,
                                               float travel_yaw_rad, const QueryCloudConfig& config) {
  const PreparedSubmapCloud p = PrepareSubmapCloud(submap, config);
  LatentCloud latent = EncodeCloud(model, p.disc.xyz).latent;
  latent.travel_yaw_rad = travel_yaw_rad;
  auto blob = EncodeLatentBlob(latent);
  if (!blob) return MakeError(blob.error());
  return LatentFeatures(std::move(blob).value(), p.leveling.cast<double>());
}

v1::LearnedFeatures LatentFeatures(std::string blob, const Eigen::Matrix3d& leveling) {
  v1::LearnedFeatures f;
  f.set_kind(kLatentFeaturesKind);
  f.set_data(std::move(blob));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) f.add_leveling(leveling(r, c));
  return f;
}

Result<Eigen::Matrix3d> ToLeveling(const v1::LearnedFeatures& features, const std::string& field) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  if (features.leveling_size() == 0) return r;
  if (features.leveling_size() != 9)
    return MakeError(field + ".leveling has " + std::to_string(features.leveling_size()) +
                     " values; give 9 (row-major 3x3) or none");
  for (int i = 0; i < 9; ++i) {
    if (!Finite(features.leveling(i))) return MakeError(field + ".leveling has a NaN or infinite value");
    r(i / 3, i % 3) = features.leveling(i);
  }
  if ((r * r.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3 || r.determinant() < 0)
    return MakeError(field + ".leveling is not a rotation matrix");
  return r;
}

Result<CheckedLatentFeatures> CheckedLatent(const v1::LearnedFeatures& features, const LearnedModel& model,
                                            const std::string& field, uint32_t max_cells) {
  if (features.kind() != kLatentFeaturesKind)
    return MakeError(field + ".kind is '" + features.kind() + "'; expected '" + kLatentFeaturesKind + "'");
  auto leveling = ToLeveling(features, field);
  if (!leveling) return MakeError(leveling.error());
  LatentDecodeConfig decode;
  decode.max_cells = max_cells;
  auto latent = DecodeLatentBlob(features.data(), decode);
  if (!latent) return MakeError(field + ".data: " + latent.error());
  if (auto st = CheckLatentModel(*latent, model); !st)
    return MakeError(field + ".data was " + st.error() + "; both sides must use the same learned weights");
  return CheckedLatentFeatures{std::move(latent).value(), *leveling};
}

Result<PointCloud> DecodeLatentFeatures(const LearnedModel& model, const v1::LearnedFeatures& features,
                                        uint32_t max_points, const std::string& field, const DecodeConfig& decode) {
  auto checked = CheckedLatent(features, model, field, max_points);
  if (!checked) return MakeError(checked.error());
  const size_t side = decode.grid_side > 0 ? decode.grid_side : model.config.decoder_side;
  if (checked->latent.size() * side * side > max_points)
    return MakeError(field + ".data decodes to more than " + std::to_string(max_points) + " points");
  const Eigen::Matrix3f back = checked->leveling.transpose().cast<float>();  // leveled frame -> cloud frame
  PointCloud out;
  const std::vector<Eigen::Vector3f> pts = DecodeLatent(model, checked->latent, decode);
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back(back * p, 0.f);
  return out;
}

const char* StatusCodeName(int code) {
  static constexpr const char* kNames[] = {"OK",
                                           "CANCELLED",
                                           "UNKNOWN",
                                           "INVALID_ARGUMENT",
                                           "DEADLINE_EXCEEDED",
                                           "NOT_FOUND",
                                           "ALREADY_EXISTS",
                                           "PERMISSION_DENIED",
                                           "RESOURCE_EXHAUSTED",
                                           "FAILED_PRECONDITION",
                                           "ABORTED",
                                           "OUT_OF_RANGE",
                                           "UNIMPLEMENTED",
                                           "INTERNAL",
                                           "UNAVAILABLE",
                                           "DATA_LOSS",
                                           "UNAUTHENTICATED"};
  return code >= 0 && code <= 16 ? kNames[code] : "UNKNOWN";
}

}  // namespace cairn::api

#pragma once
// Mapping between the wire types of cairn.v1 and the core types, shared by
// the server and the client library so both sides pack and check clouds and
// poses the same way. Every check reports the offending field by the path
// the caller passes in (e.g. "submaps[3].origin").
#include <cstdint>
#include <string>

#include "cairn/v1/cairn.pb.h"
#include "codec/draco_codec.h"
#include "codec/packed_codec.h"
#include "learned/learned_model.h"
#include "map/query_cloud.h"
#include "common/result.h"
#include "geometry/point_cloud.h"
#include "geometry/pose.h"
#include "map/types.h"

namespace cairn::api {

inline constexpr size_t kRawBytesPerPoint = 16;  // float32 x y z intensity
inline constexpr double kQuaternionNormTolerance = 1e-3;

// What a peer may send: finite is not enough (a point at 3e38 m or a pose at
// 1e300 m is finite and wrecks bounds and quantization).
struct WireLimits {
  uint32_t max_points = 2'000'000;  // per cloud
  double max_coordinate_m = 1e5;    // |x|, |y|, |z| of a point in its cloud's own frame
  double max_translation_m = 1e7;   // |x|, |y|, |z| of a pose's translation (map frame: UTM fits)
};

// Ids of sessions and submaps: 1 to 256 bytes, segments of [A-Za-z0-9._:-]
// joined by '/', no segment empty, "." or "..". Ids become file names, log
// fields and SQL values, so nothing else is accepted. `field` names it in
// the error.
inline constexpr size_t kMaxIdBytes = 256;
Status CheckId(const std::string& id, const std::string& field);

// Poses. ToPose rejects a missing pose, NaN/Inf, translations beyond
// `max_translation_m` and non-unit quaternions.
v1::Pose FromPose(const Pose& pose);
Result<Pose> ToPose(const v1::Pose& pose, const std::string& field,
                    double max_translation_m = WireLimits{}.max_translation_m);

// Raw packed clouds (little-endian float32 x y z intensity).
v1::RawPoints PackRaw(const PointCloud& cloud);
Result<PointCloud> UnpackRaw(const v1::RawPoints& raw, const WireLimits& limits, const std::string& field);

// Cloud of any encoding -> points. Draco and packed blobs are validated by the
// codec's frame and layout checks before Draco allocates; every point must
// be finite and within limits.max_coordinate_m.
Result<PointCloud> DecodeCloud(const v1::PointCloud& cloud, const WireLimits& limits, const std::string& field);
// The same with the default coordinate limit.
Result<PointCloud> DecodeCloud(const v1::PointCloud& cloud, uint32_t max_points, const std::string& field);

// Wire clouds from core clouds.
v1::PointCloud RawCloud(const PointCloud& cloud);
Result<v1::PointCloud> DracoCloud(const PointCloud& cloud, const DracoEncodeConfig& config = {});
// A packed cloud (EncodePacked): the query scan form that decodes fastest per byte.
Result<v1::PointCloud> PackedCloud(const PointCloud& cloud, const PackedEncodeConfig& config = {});

// Client-side encoding: the scan prepared as the server would (query_cloud.h),
// encoded by the learned encoder, as the Scan.learned_features of a query.
// A few kB where the raw scan is MBs; the server searches it as sent.
inline constexpr const char* kLatentFeaturesKind = "cairn-latent-1";
Result<v1::LearnedFeatures> EncodeLatentQuery(const LearnedModel& model, const PointCloud& scan,
                                              const QueryCloudConfig& config = {});

// A submap encoded by the learned encoder as a server encodes it at ingest
// (PrepareSubmapCloud), as Submap.learned_features[0]: a server with the same
// weights checks it against the geometry and stores it instead of encoding
// the submap itself. travel_yaw_rad: as Submap.travel_yaw_rad.
Result<v1::LearnedFeatures> EncodeLatentSubmap(const LearnedModel& model, const PointCloud& submap,
                                               float travel_yaw_rad, const QueryCloudConfig& config = {});

// A latent blob (codec/latent_codec.h) and its leveling (cloud frame -> the
// leveled frame of the codes) as a LearnedFeatures message.
v1::LearnedFeatures LatentFeatures(std::string blob, const Eigen::Matrix3d& leveling);

// LearnedFeatures.leveling as a rotation: 9 finite values (row-major) that
// form a rotation, or none (identity). `field` names it in errors.
Result<Eigen::Matrix3d> ToLeveling(const v1::LearnedFeatures& features, const std::string& field);

// A LearnedFeatures message checked against `model`: its kind, its leveling,
// its blob (framing, CRC, at most `max_cells` cells) and the weights that
// made the codes. Errors name `field` and say what to do.
struct CheckedLatentFeatures {
  LatentCloud latent;
  Eigen::Matrix3d leveling;  // cloud frame -> the leveled frame of the codes
};
Result<CheckedLatentFeatures> CheckedLatent(const v1::LearnedFeatures& features, const LearnedModel& model,
                                            const std::string& field, uint32_t max_cells = 2'000'000);

// A latent cloud as served (GetSubmaps with SUBMAP_ENCODING_LEARNED) decoded
// by the weights that made it, back in the cloud's own frame (the leveling
// undone). Intensity is not coded: it reads 0. Refuses a blob of other
// weights or one that would decode to more than max_points points.
// decode.grid_side draws each cell's surface with more points (learned_model.h).
Result<PointCloud> DecodeLatentFeatures(const LearnedModel& model, const v1::LearnedFeatures& features,
                                        uint32_t max_points, const std::string& field, const DecodeConfig& decode = {});

v1::Box FromAabb(const Aabb& box);
v1::Session FromSession(const Session& s);

// A gRPC status code's name ("UNAVAILABLE"; "UNKNOWN" for a code outside
// 0-16), as server logs, metrics, the CLI and cairn-load print it. Takes
// the code as an int so this library needs no gRPC headers.
const char* StatusCodeName(int code);

}  // namespace cairn::api

// QueryPlace and Localize: a scan (points or the client's latent encoding)
// to ranked candidates and a pose prior.
#include <cmath>

#include "server/camera_wire.h"
#include "server/reactors.h"
#include "server/service.h"

namespace cairn::server {
namespace {

using grpc::Status;
using grpc::StatusCode;

constexpr uint32_t kMaxTopK = 1000;

bool Finite(double v) { return std::isfinite(v); }

// Bidirectional localization: one scan read, queried on a worker, its
// result written, then the next read. A bad scan yields a result carrying
// the error instead of ending the stream (a vehicle's stream is long-lived).
class LocalizeReactor final : public grpc::ServerBidiReactor<v1::LocalizeRequest, v1::LocalizeResponse> {
 public:
  LocalizeReactor(MapServiceImpl* svc, grpc::CallbackServerContext* ctx) : svc_(svc), ctx_(ctx) {}
  void Start() {
    if (auto st = slot_.Acquire(svc_, ctx_, "Localize"); !st.ok()) return Done(st);
    StartRead(&req_);
  }
  void OnReadDone(bool ok) override {
    if (!ok) return Done(Status::OK);  // LogCall reports a vanished client as CANCELLED
    const bool queued = svc_->query_work().TrySubmit([this] {
      resp_.Clear();
      auto st = svc_->RunQuery(req_.has_scan() ? &req_.scan() : nullptr, req_.scan().sequence(), ctx_, &track_,
                               resp_.mutable_result());
      SetError(st);
      StartWrite(&resp_);
    });
    if (!queued) {
      resp_.Clear();
      resp_.mutable_result()->set_sequence(req_.scan().sequence());
      SetError(Exhausted("server work queue is full; scan dropped"));
      StartWrite(&resp_);
    }
  }
  void OnWriteDone(bool ok) override {
    if (!ok) return Done(Cancelled("write failed: the client went away"));
    ++results_;
    StartRead(&req_);
  }
  void OnDone() override { delete this; }

 private:
  void SetError(const Status& st) {
    if (st.ok()) return;
    resp_.mutable_result()->set_error_code(static_cast<int32_t>(st.error_code()));
    resp_.mutable_result()->set_error_message(st.error_message());
  }
  void Done(const Status& st) {
    svc_->LogCall("Localize", ctx_, slot_.caller(), st, start_, "results=" + std::to_string(results_));
    slot_.Release();
    Finish(st);
  }

  MapServiceImpl* svc_;
  grpc::CallbackServerContext* ctx_;
  v1::LocalizeRequest req_;
  v1::LocalizeResponse resp_;
  StreamSlot slot_;    // released when the call finishes
  StreamTrack track_;  // the stream's consistency track; one scan at a time touches it
  size_t results_ = 0;
  MapServiceImpl::Clock::time_point start_ = MapServiceImpl::Clock::now();
};

}  // namespace

Status MapServiceImpl::RunQuery(const v1::Scan* scan_or_null, uint64_t sequence, grpc::CallbackServerContext* ctx,
                                StreamTrack* stream, v1::LocalizationResult* out) {
  const auto t0 = Clock::now();
  out->set_sequence(sequence);
  if (ctx->IsCancelled()) return Cancelled("cancelled by the client");
  if (!scan_or_null) return Invalid("scan is missing");
  const v1::Scan& scan = *scan_or_null;
  const api::WireLimits wire = limits();
  std::vector<CameraFrame> frames;
  if (scan.images_size() > 0) {
    auto f = ToCameraFrames(scan.images(), "scan.images");
    if (!f) return Invalid(f.error());
    frames = std::move(f).value();
    if (!state_.place_config().vocabulary)
      return Precondition("scan.images: this server has no visual vocabulary; start it with --vocabulary "
                          "(models/cairn-vocab.safetensors) or send a point cloud");
  }
  const bool camera_only = !frames.empty() && !scan.has_cloud() && !scan.has_learned_features();
  if (scan.top_k() > kMaxTopK)
    return Invalid("scan.top_k is " + std::to_string(scan.top_k()) + ", over the limit of " + std::to_string(kMaxTopK));
  PlaceQuery q;
  auto platform = PlatformNamed(scan.platform());
  if (!platform) return Invalid("scan.platform: " + platform.error());
  q.options.platform = std::move(platform).value();
  switch (scan.descriptor_kind()) {
    case v1::DESCRIPTOR_KIND_UNSPECIFIED: break;
    case v1::DESCRIPTOR_KIND_SCAN_CONTEXT: q.options.descriptor = DescriptorKind::kScanContext; break;
    case v1::DESCRIPTOR_KIND_RETRIEVER: q.options.descriptor = DescriptorKind::kRetriever; break;
    case v1::DESCRIPTOR_KIND_FUSION: q.options.descriptor = DescriptorKind::kFusion; break;
    case v1::DESCRIPTOR_KIND_IMAGE:
      if (!camera_only) return Invalid("scan.descriptor_kind IMAGE needs scan.images and no cloud");
      break;
    default:
      return Invalid("scan.descriptor_kind " + std::to_string(scan.descriptor_kind()) +
                     " is not a known DescriptorKind");
  }
  if (camera_only && q.options.descriptor && *q.options.descriptor != DescriptorKind::kImage)
    return Invalid("scan: a query with images and no cloud is answered by descriptor IMAGE only");
  if (camera_only) q.options.descriptor = DescriptorKind::kImage;
  if (!q.options.descriptor) q.options.descriptor = default_descriptor_;  // still unset: auto, chosen with the map
  const bool wants_learned = q.options.descriptor && *q.options.descriptor != DescriptorKind::kScanContext &&
                             *q.options.descriptor != DescriptorKind::kImage;
  if ((wants_learned || scan.has_learned_features()) && !state_.place_config().learned)
    return Precondition(
        "the query needs the learned path, but this server runs without a learned model; "
        "start it with --learned-model or ask for descriptor SCAN_CONTEXT with a point cloud");
  if (scan.has_approx_position()) {
    const auto& a = scan.approx_position();
    if (!Finite(a.x_m()) || !Finite(a.y_m())) return Invalid("scan.approx_position has a NaN or infinite coordinate");
    if (!Finite(a.radius_m()) || a.radius_m() <= 0)
      return Invalid("scan.approx_position.radius_m must be finite and > 0");
    q.options.approx_position = Eigen::Vector2d(a.x_m(), a.y_m());
    q.options.approx_radius_m = a.radius_m();
  }
  q.options.top_k = scan.top_k();
  if (camera_only) {
    // No cloud to decode: the images are decoded with the features below.
  } else if (scan.has_learned_features()) {
    const auto& lf = scan.learned_features();
    if (scan.has_cloud()) return Invalid("scan: give cloud or learned_features, not both");
    const LearnedModel& learned = *state_.place_config().learned;
    auto checked = api::CheckedLatent(lf, learned, "scan.learned_features", wire.max_points);
    if (!checked) return Invalid(checked.error());
    const auto& model = learned.config;
    if (checked->latent.size() * model.decoder_side * model.decoder_side > config_.max_points_per_cloud)
      return Invalid("scan.learned_features.data decodes to more than max_points_per_cloud points");
    LatentQuery lq;
    lq.latent = std::move(checked->latent);
    lq.leveling = checked->leveling;
    q.latent = std::move(lq);
  } else {
    auto cloud = api::DecodeCloud(scan.cloud(), wire, "scan.cloud");
    if (!cloud) return Invalid(cloud.error());
    if (cloud->size() < kMinCloudPoints)
      return Invalid("scan.cloud has " + std::to_string(cloud->size()) + " points; at least " +
                     std::to_string(kMinCloudPoints) + " are needed");
    q.scan = std::move(cloud).value();
  }
  const double decode_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();

  auto map = state_.place_map();
  if (!map) return {StatusCode::UNAVAILABLE, "the index is still loading; retry when health reports SERVING"};
  if (map->size() == 0) return Precondition("the map has no committed submaps; ingest and commit a session first");
  if ((wants_learned || q.latent) && map->retriever_index().size() == 0)
    return Precondition(
        "the map has no Retriever descriptors: its submaps were ingested without a learned model; "
        "re-ingest with --learned-model or ask for descriptor SCAN_CONTEXT with a point cloud");
  if (!frames.empty() && map->image_index().size() == 0)
    return Precondition("scan.images: the map has no camera keyframes; ingest sessions with Submap.images first");
  if (!q.options.descriptor)
    q.options.descriptor = map->retriever_complete() ? DescriptorKind::kFusion : DescriptorKind::kScanContext;
  std::optional<LocalizationResult> camera;
  if (!frames.empty()) {
    auto features = ComputeImageQueryFeatures(frames, map->config());
    if (!features) return Invalid("scan." + features.error());
    auto c = LocalizeImages(*map, *features, q.options, camera_localizer_);
    if (!c) return Internal(c.error());
    camera = std::move(c).value();
  }
  Result<LocalizationResult> r = camera_only ? Result<LocalizationResult>(*camera) : cairn::Localize(*map, q, localizer_);
  if (!r) return Internal(r.error());
  if (camera && !camera_only) FuseCamera(*r, *camera);
  if (stream) {
    const StreamVerdict v = CheckStream(stream, scan.time_ns(), q.options.platform, &r->prior);
    out->set_stream_consistent(v.consistent);
    out->set_stream_agreeing(static_cast<uint32_t>(v.agreeing));
  }

  for (const Candidate& c : r->candidates) {
    auto* o = out->add_candidates();
    o->set_submap_id(c.submap_id);
    o->set_session_id(c.session_id);
    o->set_descriptor_distance(c.descriptor_distance);
    o->set_verification_score(c.verification_score);
    o->set_rank(c.rank);
    o->set_yaw_rad(c.yaw_rad);
    o->set_scan_context_distance(c.scan_context_distance);
    o->set_retriever_distance(c.retriever_distance);
  }
  const PosePrior& p = r->prior;
  auto* prior = out->mutable_pose_prior();
  prior->set_valid(p.valid);
  if (p.valid) {
    *prior->mutable_pose() = api::FromPose(p.pose);
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) prior->add_covariance(p.covariance(i, j));
  }
  prior->set_fitness(p.fitness);
  prior->set_rmse_m(p.rmse_m);
  prior->set_inliers(p.inliers);
  prior->set_reliable(p.reliable);
  prior->set_unreliable_reason(p.reason);
  prior->set_submap_id(p.submap_id);
  out->set_trigger_fired(r->trigger_fired);
  out->set_reranked(r->reranked);
  switch (*q.options.descriptor) {
    case DescriptorKind::kScanContext: out->set_descriptor_kind(v1::DESCRIPTOR_KIND_SCAN_CONTEXT); break;
    case DescriptorKind::kRetriever: out->set_descriptor_kind(v1::DESCRIPTOR_KIND_RETRIEVER); break;
    case DescriptorKind::kFusion: out->set_descriptor_kind(v1::DESCRIPTOR_KIND_FUSION); break;
    case DescriptorKind::kImage: out->set_descriptor_kind(v1::DESCRIPTOR_KIND_IMAGE); break;
  }
  auto* t = out->mutable_timing();
  t->set_decode_ms(decode_ms);
  t->set_descriptor_ms(r->times.descriptor_ms);
  t->set_retrieval_ms(r->times.retrieval_ms);
  t->set_verification_ms(r->times.verification_ms);
  t->set_pose_ms(r->times.pose_ms);
  t->set_server_total_ms(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  metrics_.Stage("decode", decode_ms / 1000.0);
  metrics_.Stage("descriptor", r->times.descriptor_ms / 1000.0);
  metrics_.Stage("retrieval", r->times.retrieval_ms / 1000.0);
  metrics_.Stage("verification", r->times.verification_ms / 1000.0);
  metrics_.Stage("pose", r->times.pose_ms / 1000.0);
  return Status::OK;
}

grpc::ServerUnaryReactor* MapServiceImpl::QueryPlace(grpc::CallbackServerContext* ctx, const v1::QueryPlaceRequest* req,
                                                     v1::QueryPlaceResponse* resp) {
  return Unary("QueryPlace", ctx, query_work_, [this, ctx, req, resp]() -> Status {
    return RunQuery(req->has_scan() ? &req->scan() : nullptr, req->scan().sequence(), ctx, nullptr,
                    resp->mutable_result());
  });
}

grpc::ServerBidiReactor<v1::LocalizeRequest, v1::LocalizeResponse>* MapServiceImpl::Localize(
    grpc::CallbackServerContext* ctx) {
  auto* r = new LocalizeReactor(this, ctx);
  r->Start();
  return r;
}

}  // namespace cairn::server

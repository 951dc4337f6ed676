// IngestSubmaps, IngestSubmapsAcked and IngestScans: validation, the
// descriptors, and one store transaction per message.
#include <cmath>
#include <cstring>
#include <optional>
#include <set>

#include "codec/latent_codec.h"
#include "common/parallel.h"
#include "ingest/ingest.h"
#include "map/submap_builder.h"
#include "map/travel_yaw.h"
#include "server/camera_wire.h"
#include "server/reactors.h"
#include "server/service.h"

namespace cairn::server {
namespace {

using grpc::Status;
using grpc::StatusCode;

bool SamePose(const Pose& a, const Pose& b) {
  return (a.translation() - b.translation()).norm() < 1e-9 && RotationAngle(a, b) < 1e-9;
}

// Travel yaws of the message's submaps sent without one (map/travel_yaw.h).
std::vector<double> EstimatedTravelYaws(const v1::IngestSubmapsRequest& req, double max_translation_m) {
  std::vector<TravelSample> samples(req.submaps_size());
  for (int i = 0; i < req.submaps_size(); ++i) {
    const v1::Submap& s = req.submaps(i);
    samples[i].session_id = s.session_id();
    samples[i].time_ns = s.time_ns();
    if (s.has_origin())
      if (auto o = api::ToPose(s.origin(), "origin", max_translation_m); o.ok()) samples[i].origin = *o;
  }
  return EstimateTravelYaws(samples);
}

// The retriever_scan descriptor blob from a client-encoded reference scan,
// described in the submap's travel frame like the submap itself.
Result<std::string> ReferenceScanDescriptor(const v1::LearnedFeatures& lf, const LearnedModel& model,
                                            double travel_yaw_rad, uint32_t max_cells, const std::string& field) {
  auto checked = api::CheckedLatent(lf, model, field, max_cells);
  if (!checked) return MakeError(checked.error());
  LatentCloud& latent = checked->latent;
  if (latent.size() == 0) return MakeError(field + ".data holds no cells; encode the reference scan's points");
  latent.travel_yaw_rad = TravelYaw(travel_yaw_rad);
  return RetrieverDescriptorBlob(model, latent);
}

class IngestReactor final : public OrderedReadReactor<v1::IngestSubmapsRequest, v1::IngestSubmapsResponse> {
 public:
  IngestReactor(MapServiceImpl* svc, grpc::CallbackServerContext* ctx, v1::IngestSubmapsResponse* resp)
      : OrderedReadReactor(svc, ctx, resp, "IngestSubmaps") {}

 private:
  Status Handle(const v1::IngestSubmapsRequest& m) override {
    return svc_->IngestBatch(m, caller(), resp_->mutable_stored_ids(), resp_->mutable_already_present_ids());
  }
  Status EndOfStream() override { return Status::OK; }  // everything the client sent is stored
  std::string Detail() const override {
    return "stored=" + std::to_string(resp_->stored_ids_size()) +
           " present=" + std::to_string(resp_->already_present_ids_size());
  }
};

// IngestSubmapsAcked: as IngestReactor, but each message is answered with an
// ack once durable (read, store on a worker, write the ack, read the next).
class AckedIngestReactor final : public grpc::ServerBidiReactor<v1::IngestSubmapsRequest, v1::IngestSubmapsAck> {
 public:
  AckedIngestReactor(MapServiceImpl* svc, grpc::CallbackServerContext* ctx) : svc_(svc), ctx_(ctx) {}
  void Start() {
    if (auto st = slot_.Acquire(svc_, ctx_, "IngestSubmapsAcked"); !st.ok()) return Done(st);
    StartRead(&req_);
  }
  void OnReadDone(bool ok) override {
    if (!ok) return Done(Status::OK);  // half-closed: every message was acknowledged
    const bool queued = svc_->store_work().TrySubmit([this] {
      if (ctx_->IsCancelled()) return Done(Cancelled("cancelled by the client"));
      ack_.Clear();
      ack_.set_message_index(messages_);
      if (auto st = svc_->IngestBatch(req_, slot_.caller(), ack_.mutable_stored_ids(),
                                         ack_.mutable_already_present_ids()); !st.ok())
        return Done(Status(st.error_code(), "message " + std::to_string(messages_) + ": " + st.error_message()));
      stored_ += ack_.stored_ids_size();
      present_ += ack_.already_present_ids_size();
      StartWrite(&ack_);
    });
    if (!queued) Done(Exhausted("server work queue is full; resume after the last acknowledged message"));
  }
  void OnWriteDone(bool ok) override {
    if (!ok) return Done(Cancelled("write failed: the client went away"));
    ++messages_;
    StartRead(&req_);
  }
  void OnDone() override { delete this; }

 private:
  void Done(const Status& st) {
    svc_->LogCall("IngestSubmapsAcked", ctx_, slot_.caller(), st, start_,
                  "acked=" + std::to_string(messages_) + " stored=" + std::to_string(stored_) +
                      " present=" + std::to_string(present_));
    slot_.Release();
    Finish(st);
  }

  MapServiceImpl* svc_;
  grpc::CallbackServerContext* ctx_;
  v1::IngestSubmapsRequest req_;
  v1::IngestSubmapsAck ack_;
  StreamSlot slot_;
  uint64_t messages_ = 0;
  int stored_ = 0, present_ = 0;
  MapServiceImpl::Clock::time_point start_ = MapServiceImpl::Clock::now();
};

// IngestScans: the server runs the submap builder over the stream and stores
// each submap as it completes; a stream holds one partly reassembled scan
// plus the builder's window of scans.
class IngestScansReactor final : public OrderedReadReactor<v1::IngestScansRequest, v1::IngestScansResponse> {
 public:
  IngestScansReactor(MapServiceImpl* svc, grpc::CallbackServerContext* ctx, v1::IngestScansResponse* resp)
      : OrderedReadReactor(svc, ctx, resp, "IngestScans") {}

 private:
  Status Handle(const v1::IngestScansRequest& m) override {
    if (session_.empty()) {
      if (auto st = CheckWritable(svc_->state().store()); !st.ok()) return st;
      if (auto st = CheckSessionScope(caller(), m.session_id(), "session_id"); !st.ok()) return st;
      if (auto st = CheckOpenSession(svc_->state().store(), m.session_id(), "session_id"); !st.ok()) return st;
      auto platform = svc_->PlatformNamed(m.platform());
      if (!platform) return Invalid("platform: " + platform.error());
      platform_ = platform->name;  // resolved: an empty name is the server's default_platform
      builder_ = SubmapBuilder(SubmapBuilderConfigFor(*platform));
      session_ = m.session_id();
    } else if (m.session_id() != session_) {
      return Invalid("session_id differs from the stream's session '" + session_ + "' (one session per stream)");
    } else if (!m.platform().empty() && m.platform() != platform_) {
      return Invalid("platform '" + m.platform() + "' differs from the stream's '" + platform_ +
                     "' (one platform per stream, named in its first message or the server's default_platform)");
    }
    const uint32_t count = std::max<uint32_t>(m.chunk_count(), 1);
    const std::string scan = "scan " + std::to_string(m.sequence());
    if (m.chunk_index() >= count)
      return Invalid("chunk_index " + std::to_string(m.chunk_index()) + " is not below chunk_count " +
                     std::to_string(count));
    if (pending_) {
      if (m.sequence() != pending_seq_)
        return Invalid("chunk_index: scan " + std::to_string(pending_seq_) + " ended after " +
                       std::to_string(next_chunk_) + " of " + std::to_string(pending_count_) +
                       " chunks (a chunk is missing or " + scan + " was interleaved)");
      if (count != pending_count_)
        return Invalid("chunk_count " + std::to_string(count) + " differs from " + std::to_string(pending_count_) +
                       " given by chunk 0 of " + scan);
      if (m.chunk_index() != next_chunk_)
        return Invalid("chunk_index " + std::to_string(m.chunk_index()) + " of " + scan + ", expected " +
                       std::to_string(next_chunk_) + " (chunks must arrive in order, none missing)");
    } else {
      if (m.chunk_index() != 0)
        return Invalid("chunk_index " + std::to_string(m.chunk_index()) + " starts " + scan +
                       ", expected 0 (chunks must arrive in order, none missing)");
      if (have_last_ && m.sequence() <= last_seq_)
        return Invalid("sequence " + std::to_string(m.sequence()) + " is not above the previous scan's " +
                       std::to_string(last_seq_) + " (scans go in travel order, each once)");
      if (!m.has_pose()) return Invalid("pose is missing");
      auto pose = api::ToPose(m.pose(), "pose", svc_->limits().max_translation_m);
      if (!pose) return Invalid(pose.error());
      pending_ = true;
      pending_seq_ = m.sequence();
      pending_count_ = count;
      pending_pose_ = *pose;
      pending_time_ns_ = m.time_ns();
      next_chunk_ = 0;
      cloud_ = PointCloud{};
    }
    // Each chunk is bounded on its own and the scan over its chunks, so no
    // sequence of chunks grows the reassembly past max_points_per_cloud.
    const api::WireLimits limits = svc_->limits();
    auto chunk = api::DecodeCloud(m.cloud(), limits, "cloud");
    if (!chunk) return Invalid(chunk.error());
    if (cloud_.size() + chunk->size() > limits.max_points)
      return Invalid("cloud: " + scan + " has more than " + std::to_string(limits.max_points) +
                     " points over its chunks (max_points_per_cloud)");
    cloud_.reserve(cloud_.size() + chunk->size());
    for (size_t i = 0; i < chunk->size(); ++i) cloud_.push_back(chunk->xyz[i], chunk->intensity[i]);
    if (++next_chunk_ < pending_count_) return Status::OK;

    pending_ = false;
    have_last_ = true;
    last_seq_ = pending_seq_;
    resp_->set_scans(resp_->scans() + 1);
    auto built = builder_.Add(cloud_, pending_pose_, pending_time_ns_);
    cloud_ = PointCloud{};
    return svc_->StoreBuiltSubmaps(built, session_, resp_);
  }

  Status EndOfStream() override {
    if (pending_)
      return Invalid("end of stream: chunk_index: scan " + std::to_string(pending_seq_) + " ended after " +
                     std::to_string(next_chunk_) + " of " + std::to_string(pending_count_) + " chunks");
    if (session_.empty()) return Status::OK;  // an empty stream stores nothing
    return svc_->StoreBuiltSubmaps(builder_.Finish(), session_, resp_);
  }

  std::string Detail() const override {
    return "scans=" + std::to_string(resp_->scans()) + " stored=" + std::to_string(resp_->stored_ids_size()) +
           " present=" + std::to_string(resp_->already_present_ids_size());
  }

  std::string session_;
  std::string platform_;   // as the first message named it
  SubmapBuilder builder_;  // the tools' defaults for the platform, so both paths build the same submaps
  bool have_last_ = false;
  uint64_t last_seq_ = 0;
  // The scan being reassembled from chunks.
  bool pending_ = false;
  uint64_t pending_seq_ = 0;
  uint32_t pending_count_ = 0, next_chunk_ = 0;
  Pose pending_pose_ = Pose::Identity();
  int64_t pending_time_ns_ = 0;
  PointCloud cloud_;
};

}  // namespace

// A submap of an ingest message that passed validation and is not stored
// yet: what its descriptors are computed from, and the record they go into.
struct MapServiceImpl::IngestItem {
  int index = 0;
  std::string field;  // "submaps[i]"
  PointCloud cloud;
  std::optional<GivenLatent> given;
  std::vector<CameraFrame> frames;
  double travel_yaw = 0;
  SubmapRecord record;
  std::optional<SubmapRecord> existing;  // stored under this id already
  Status status;
};

Status MapServiceImpl::DecodeGeometry(const v1::Submap& s, const api::WireLimits& wire, IngestItem* item) const {
  // The sender's own latent cloud: stored instead of encoding the geometry
  // here, once checked against it (ComputeSubmapDescriptors). Like
  // reference_scan_features, ignored by a server without a learned model.
  // A re-send's is checked too: bad input is refused whether or not the
  // submap is stored already.
  if (s.learned_features_size() == 1 && state_.place_config().learned) {
    auto checked = api::CheckedLatent(s.learned_features(0), *state_.place_config().learned,
                                      item->field + ".learned_features[0]", wire.max_points);
    if (!checked) return Invalid(checked.error());
    item->given = GivenLatent{std::move(checked->latent), checked->leveling.cast<float>()};
  }
  auto cloud = api::DecodeCloud(s.geometry(), wire, item->field + ".geometry");
  if (!cloud) return Invalid(cloud.error());
  if (s.geometry().has_draco()) {
    item->record.geometry = s.geometry().draco().blob();
  } else {
    auto encoded = EncodeDraco(*cloud);
    if (!encoded) return Invalid(item->field + ".geometry: " + encoded.error());
    item->record.geometry = std::move(encoded).value();
  }
  item->cloud = std::move(cloud).value();
  item->record.meta.bounds_map = MapBounds(item->cloud, item->record.meta.origin);
  item->record.meta.point_count = item->cloud.size();
  return Status::OK;
}

Status MapServiceImpl::ComputeDescriptors(const v1::Submap& s, const api::WireLimits& wire, IngestItem* item) const {
  const std::string& field = item->field;
  auto desc = ComputeSubmapDescriptors(item->cloud, state_.place_config(), item->travel_yaw, nullptr,
                                       item->given ? &*item->given : nullptr);
  if (!desc)
    return Invalid(field +
                   (desc.failure().input == SubmapInput::kGivenLatent ? ".learned_features[0]: " : ".geometry: ") +
                   desc.error());
  if (!item->frames.empty()) {
    auto images = ComputeImageDescriptors(item->cloud, item->frames, state_.place_config());
    if (!images) return Invalid(field + "." + images.error());
    desc->descriptors.merge(images->descriptors);
    desc->local_features.merge(images->local_features);
  }
  if (s.has_reference_scan_features() && state_.place_config().learned) {
    auto ref = ReferenceScanDescriptor(s.reference_scan_features(), *state_.place_config().learned, item->travel_yaw,
                                       wire.max_points, field + ".reference_scan_features");
    if (!ref) return Invalid(ref.error());
    desc->descriptors[kRetrieverScanKind] = std::move(ref).value();
  }
  item->record.descriptors = std::move(desc->descriptors);
  item->record.local_features = std::move(desc->local_features);
  return Status::OK;
}

Status MapServiceImpl::IngestBatch(const v1::IngestSubmapsRequest& req, const Caller& caller,
                                   google::protobuf::RepeatedPtrField<std::string>* stored,
                                   google::protobuf::RepeatedPtrField<std::string>* present_out) {
  if (auto st = CheckWritable(state_.store()); !st.ok()) return st;
  if (req.submaps_size() == 0) return Invalid("submaps is empty");
  if (req.submaps_size() > config_.max_submaps_per_message)
    return Invalid("submaps has " + std::to_string(req.submaps_size()) + " entries, over the limit of " +
                   std::to_string(config_.max_submaps_per_message) + " per message; send smaller batches");
  const api::WireLimits wire = limits();
  MapStore& store = state_.store();
  std::vector<SubmapRecord> batch;
  std::vector<std::string> present;
  std::set<std::string> ids, open_sessions;
  const std::vector<double> estimated_yaw = EstimatedTravelYaws(req, wire.max_translation_m);
  std::vector<IngestItem> items;
  for (int i = 0; i < req.submaps_size(); ++i) {
    const v1::Submap& s = req.submaps(i);
    const std::string field = "submaps[" + std::to_string(i) + "]";
    if (auto st = CheckId(s.id(), field + ".id"); !st.ok()) return st;
    if (!ids.insert(s.id()).second) return Invalid(field + ".id '" + s.id() + "' appears twice in this message");
    if (!open_sessions.count(s.session_id())) {
      if (auto st = CheckSessionScope(caller, s.session_id(), field + ".session_id"); !st.ok()) return st;
      if (auto st = CheckOpenSession(store, s.session_id(), field + ".session_id"); !st.ok()) return st;
      open_sessions.insert(s.session_id());
    }
    auto frames = ToCameraFrames(s.images(), field + ".images");
    if (!frames) return Invalid(frames.error());
    if (!s.has_origin()) return Invalid(field + ".origin is missing");
    auto origin = api::ToPose(s.origin(), field + ".origin", wire.max_translation_m);
    if (!origin) return Invalid(origin.error());
    if (!s.has_geometry()) return Invalid(field + ".geometry is missing");
    if (s.has_travel_yaw_rad() && !std::isfinite(s.travel_yaw_rad()))
      return Invalid(field + ".travel_yaw_rad must be a finite angle in radians");
    if (s.learned_features_size() > 1)
      return Invalid(field + ".learned_features has " + std::to_string(s.learned_features_size()) +
                     " entries; send one (kind '" + api::kLatentFeaturesKind + "') or none");

    if (auto existing = store.GetSubmap(s.id(), /*include_uncommitted=*/true); existing.ok()) {
      // Idempotency without recomputing descriptors: an identical re-send is
      // recognised from the stored record (compared below, once decoded); a
      // different one is refused.
      IngestItem item;
      item.index = i;
      item.field = field;
      item.existing = std::move(existing).value();
      item.record.meta.origin = *origin;
      items.push_back(std::move(item));
      continue;
    }
    IngestItem item;
    item.index = i;
    item.field = field;
    item.frames = std::move(frames).value();
    item.record.meta.id = s.id();
    item.record.meta.session_id = s.session_id();
    item.record.meta.origin = *origin;
    item.record.meta.time_ns = s.time_ns();
    items.push_back(std::move(item));
  }

  // Each submap on one thread from decoding to descriptors, so that its
  // points are still in that core's cache: the points, checked, and the
  // blob to store (Draco bytes as sent, their frame, layout and claimed
  // bound verified by decoding; other forms encoded here), a sent latent
  // checked, then (new submaps only) the descriptors, the costly part.
  const int threads = ThreadsOrCores(config_.ingest_threads);
  ParallelFor(items.size(), threads, [&](size_t k) {
    IngestItem& item = items[k];
    const v1::Submap& s = req.submaps(item.index);
    item.status = DecodeGeometry(s, wire, &item);
    if (!item.status.ok() || item.existing) return;
    if (item.cloud.size() < kMinCloudPoints) {
      item.status = Invalid(item.field + ".geometry has " + std::to_string(item.cloud.size()) + " points; at least " +
                            std::to_string(kMinCloudPoints) + " are needed");
      return;
    }
    // Travel yaw: as sent, else the one the sent latent carries (a submap
    // copied from another server), else estimated from the batch.
    item.travel_yaw = s.has_travel_yaw_rad() ? s.travel_yaw_rad()
                      : item.given           ? item.given->latent.travel_yaw_rad
                                             : estimated_yaw[static_cast<size_t>(item.index)];
    item.status = ComputeDescriptors(s, wire, &item);
  });
  // The first failure in message order answers the call.
  for (IngestItem& item : items) {
    if (!item.status.ok()) return item.status;
    if (!item.existing) continue;
    const v1::Submap& s = req.submaps(item.index);
    const SubmapRecord& e = *item.existing;
    if (e.meta.session_id == s.session_id() && e.geometry == item.record.geometry && e.meta.time_ns == s.time_ns() &&
        SamePose(e.meta.origin, item.record.meta.origin)) {
      present.push_back(s.id());
      continue;
    }
    return {StatusCode::ALREADY_EXISTS,
            item.field + ".id: a different submap is already stored as '" + s.id() + "' (ids are immutable)"};
  }
  batch.reserve(items.size());
  for (IngestItem& item : items)
    if (!item.existing) batch.push_back(std::move(item.record));
  if (!batch.empty()) {
    auto outcomes = store.PutSubmaps(batch);
    if (!outcomes) return StoreFailed(outcomes);
    uint64_t new_submaps = 0, new_bytes = 0;
    for (size_t i = 0; i < batch.size(); ++i) {
      const bool fresh = (*outcomes)[i] == PutOutcome::kStored;
      (fresh ? stored->Add() : present_out->Add())->assign(batch[i].meta.id);
      if (!fresh) continue;
      ++new_submaps;
      new_bytes += batch[i].geometry.size();
      for (const auto& [k, v] : batch[i].descriptors) new_bytes += v.size();
      for (const auto& [k, v] : batch[i].local_features) new_bytes += v.size();
    }
    metrics_.Ingested(new_submaps, new_bytes);
  }
  for (auto& id : present) present_out->Add(std::move(id));
  return Status::OK;
}

Status MapServiceImpl::StoreBuiltSubmaps(const std::vector<BuiltSubmap>& built, const std::string& session_id,
                                         v1::IngestScansResponse* resp) {
  if (built.empty()) return Status::OK;
  MapStore& store = state_.store();
  std::vector<SubmapRecord> batch;
  for (const BuiltSubmap& b : built) {
    const std::string id = SubmapId(session_id, b.sequence);
    if (b.cloud.size() < kMinCloudPoints)
      return Invalid("cloud: submap '" + id + "' built from the scans has " + std::to_string(b.cloud.size()) +
                     " points; at least " + std::to_string(kMinCloudPoints) + " are needed");
    // A re-sent stream rebuilds the same submaps: recognise them from the
    // stored record before paying for descriptors.
    if (auto existing = store.GetSubmap(id, /*include_uncommitted=*/true); existing.ok()) {
      auto plain = MakeSubmapRecord(b, session_id, DracoEncodeConfig{});
      if (!plain) return StoreFailed(plain);
      if (existing->meta.session_id == session_id && existing->geometry == plain->geometry &&
          existing->meta.time_ns == plain->meta.time_ns && SamePose(existing->meta.origin, plain->meta.origin)) {
        resp->add_already_present_ids(id);
        continue;
      }
      return {StatusCode::ALREADY_EXISTS, "submap '" + id +
                                              "' is already stored with different contents: a stream must resend "
                                              "the same scans from the start of the drive"};
    }
    auto record = MakeSubmapRecord(b, session_id, DracoEncodeConfig{}, &state_.place_config());
    if (!record) return Invalid("cloud: " + record.error());
    batch.push_back(std::move(record).value());
  }
  if (batch.empty()) return Status::OK;
  auto outcomes = store.PutSubmaps(batch);
  if (!outcomes) return StoreFailed(outcomes);
  for (size_t i = 0; i < batch.size(); ++i)
    ((*outcomes)[i] == PutOutcome::kStored ? resp->add_stored_ids() : resp->add_already_present_ids())
        ->assign(batch[i].meta.id);
  return Status::OK;
}

grpc::ServerReadReactor<v1::IngestSubmapsRequest>* MapServiceImpl::IngestSubmaps(grpc::CallbackServerContext* ctx,
                                                                                 v1::IngestSubmapsResponse* resp) {
  return IngestReactor::New<IngestReactor>(this, ctx, resp);
}

grpc::ServerBidiReactor<v1::IngestSubmapsRequest, v1::IngestSubmapsAck>* MapServiceImpl::IngestSubmapsAcked(
    grpc::CallbackServerContext* ctx) {
  auto* r = new AckedIngestReactor(this, ctx);
  r->Start();
  return r;
}

grpc::ServerReadReactor<v1::IngestScansRequest>* MapServiceImpl::IngestScans(grpc::CallbackServerContext* ctx,
                                                                             v1::IngestScansResponse* resp) {
  return IngestScansReactor::New<IngestScansReactor>(this, ctx, resp);
}

}  // namespace cairn::server

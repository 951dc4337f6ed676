#include "server/service.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>
#include <set>

#include <spdlog/spdlog.h>

#include "client/convert.h"
#include "codec/latent_codec.h"
#include "map/ingest.h"
#include "map/submap_builder.h"

namespace cairn::server {
namespace {

using grpc::Status;
using grpc::StatusCode;

// Localize() needs this many points after thinning to say anything; checked
// here so a too-small scan is the client's error, not an internal one.
constexpr size_t kMinScanPoints = 100;
constexpr size_t kMaxIdBytes = 256;
constexpr uint32_t kMaxTopK = 1000;

Status Invalid(const std::string& m) { return {StatusCode::INVALID_ARGUMENT, m}; }
Status NotFound(const std::string& m) { return {StatusCode::NOT_FOUND, m}; }
Status Precondition(const std::string& m) { return {StatusCode::FAILED_PRECONDITION, m}; }
Status Exhausted(const std::string& m) { return {StatusCode::RESOURCE_EXHAUSTED, m}; }
Status Internal(const std::string& m) { return {StatusCode::INTERNAL, m}; }

const char* CodeName(StatusCode c) {
  switch (c) {
    case StatusCode::OK: return "OK";
    case StatusCode::CANCELLED: return "CANCELLED";
    case StatusCode::UNKNOWN: return "UNKNOWN";
    case StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case StatusCode::NOT_FOUND: return "NOT_FOUND";
    case StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case StatusCode::ABORTED: return "ABORTED";
    case StatusCode::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case StatusCode::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case StatusCode::INTERNAL: return "INTERNAL";
    case StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case StatusCode::DATA_LOSS: return "DATA_LOSS";
    default: return "UNAUTHENTICATED";
  }
}

Status CheckId(const std::string& id, const std::string& field) {
  if (id.empty()) return Invalid(field + " is empty");
  if (id.size() > kMaxIdBytes)
    return Invalid(field + " is " + std::to_string(id.size()) + " bytes, over the limit of " +
                   std::to_string(kMaxIdBytes));
  return Status::OK;
}

// The session must exist (NOT_FOUND) and be open (FAILED_PRECONDITION).
Status CheckOpenSession(MapStore& store, const std::string& id, const std::string& field) {
  if (auto st = CheckId(id, field); !st.ok()) return st;
  auto s = store.GetSession(id);
  if (!s) return NotFound(field + ": " + s.error());
  if (s->state == SessionState::kCommitted)
    return Precondition(field + ": session '" + id + "' is committed and cannot be written to; use a new session");
  return Status::OK;
}

bool SamePose(const Pose& a, const Pose& b) {
  return (a.translation() - b.translation()).norm() < 1e-9 && RotationAngle(a, b) < 1e-9;
}

// Direction of travel in each submap's frame, for submaps sent without
// travel_yaw_rad: the chord between its neighbours in time among the same
// session's submaps of the message (one neighbour at the ends); 0 alone or
// where they lie under 1 m apart. Submaps with bad origins get 0 (the
// caller refuses them).
std::vector<double> EstimateTravelYaws(const v1::IngestSubmapsRequest& req) {
  std::vector<double> yaw(req.submaps_size(), 0.0);
  std::map<std::string, std::vector<std::pair<int64_t, int>>> by_session;
  std::vector<std::optional<Pose>> origin(req.submaps_size());
  for (int i = 0; i < req.submaps_size(); ++i) {
    const v1::Submap& s = req.submaps(i);
    if (!s.has_origin()) continue;
    if (auto o = api::ToPose(s.origin(), "origin"); o.ok()) {
      origin[i] = *o;
      by_session[s.session_id()].push_back({s.time_ns(), i});
    }
  }
  for (auto& [session, order] : by_session) {
    std::sort(order.begin(), order.end());
    for (size_t k = 0; k < order.size(); ++k) {
      const int i = order[k].second;
      const int prev = order[k > 0 ? k - 1 : k].second, next = order[k + 1 < order.size() ? k + 1 : k].second;
      const Eigen::Vector3d chord =
          origin[i]->linear().transpose() * (origin[next]->translation() - origin[prev]->translation());
      if (chord.head<2>().norm() >= 1.0) yaw[i] = std::atan2(chord.y(), chord.x());
    }
  }
  return yaw;
}

// The retriever_scan descriptor blob from a client-encoded reference scan,
// described in the submap's travel frame like the submap itself.
Result<std::string> ReferenceScanDescriptor(const v1::LearnedFeatures& lf, const LearnedModel& model,
                                            double travel_yaw_rad, const std::string& field) {
  auto checked = api::CheckedLatent(lf, model, field);
  if (!checked) return MakeError(checked.error());
  LatentCloud& latent = checked->latent;
  if (latent.size() == 0) return MakeError(field + ".data holds no cells; encode the reference scan's points");
  latent.travel_yaw_rad = TravelYaw(travel_yaw_rad);
  return RetrieverDescriptorBlob(model, latent);
}

Status CheckEncoding(int encoding, const std::string& field) {
  if (!v1::SubmapEncoding_IsValid(encoding))
    return Invalid(field + " is " + std::to_string(encoding) + ", not a SubmapEncoding value");
  return Status::OK;
}

// The submap as `encoding` asks: the Draco bytes as stored (never
// recompressed), and/or the stored latent cloud with its leveling.
Status FillSubmap(const SubmapRecord& r, v1::SubmapEncoding encoding, const PlaceConfig& place, v1::Submap* out) {
  out->set_id(r.meta.id);
  out->set_session_id(r.meta.session_id);
  *out->mutable_origin() = api::FromPose(r.meta.origin);
  out->set_time_ns(r.meta.time_ns);
  if (encoding != v1::SUBMAP_ENCODING_LEARNED) out->mutable_geometry()->mutable_draco()->set_blob(r.geometry);
  *out->mutable_bounds_map() = api::FromAabb(r.meta.bounds_map);
  out->set_point_count(r.meta.point_count);
  if (encoding != v1::SUBMAP_ENCODING_LEARNED && encoding != v1::SUBMAP_ENCODING_BOTH) return Status::OK;
  const auto latent = r.local_features.find(kLatentKind);
  if (latent == r.local_features.end()) {
    if (encoding == v1::SUBMAP_ENCODING_BOTH) return Status::OK;
    return Precondition("submap '" + r.meta.id +
                        "' has no learned features (stored by a server without --learned-model); "
                        "ask for SUBMAP_ENCODING_DRACO");
  }
  Eigen::Matrix3f leveling;
  if (auto lb = r.local_features.find(kLatentLevelingKind); lb != r.local_features.end()) {
    auto l = DeserializeLeveling(lb->second);
    if (!l) return Internal("submap '" + r.meta.id + "': " + l.error());
    leveling = *l;
  } else {
    // Stored before the leveling was kept: recompute it as ingest did.
    auto cloud = DecodeDraco(r.geometry);
    if (!cloud) return Internal("submap '" + r.meta.id + "': " + cloud.error());
    leveling = PlaceLeveling(*cloud, place);
  }
  *out->add_learned_features() = api::LatentFeatures(latent->second, leveling.cast<double>());
  return Status::OK;
}

bool Finite(double v) { return std::isfinite(v); }

// Distance in x/y from a point to a box; 0 inside.
double DistanceXY(const Aabb& b, double x, double y) {
  const double dx = std::max({double{b.min.x()} - x, 0.0, x - double{b.max.x()}});
  const double dy = std::max({double{b.min.y()} - y, 0.0, y - double{b.max.y()}});
  return std::hypot(dx, dy);
}

// Streams committed submaps by id, one per message, reading each from the
// store just before it is written so memory stays at one submap per call.
// (Store reads run on gRPC's callback thread: a blob read is ~1 ms.)
// A streaming call's admission under max_concurrent_streams; the slot is
// given back when its owner (a reactor) is destroyed.
class StreamSlot {
 public:
  StreamSlot() = default;
  StreamSlot(const StreamSlot&) = delete;
  StreamSlot& operator=(const StreamSlot&) = delete;
  ~StreamSlot() {
    if (svc_) svc_->ReleaseStream();
  }
  // OK when admitted, RESOURCE_EXHAUSTED naming the limit otherwise.
  Status Acquire(MapServiceImpl* svc) {
    if (!svc->AcquireStream())
      return Exhausted("too many concurrent streams (limit " + std::to_string(svc->config().max_concurrent_streams) +
                       "); retry later");
    svc_ = svc;
    return Status::OK;
  }

 private:
  MapServiceImpl* svc_ = nullptr;
};

template <class Resp>
class SubmapWriter final : public grpc::ServerWriteReactor<Resp> {
 public:
  // `first`: an extra message sent before the submaps (GetRegion's header).
  // `missing_is_error`: unknown ids end the call with NOT_FOUND (GetSubmaps);
  // otherwise they are skipped (a region's submap deleted meanwhile).
  SubmapWriter(MapServiceImpl* svc, grpc::CallbackServerContext* ctx, const char* method,
               std::vector<std::string> ids, std::optional<Resp> first, bool missing_is_error,
               v1::SubmapEncoding encoding, std::optional<Status> fail = std::nullopt)
      : svc_(svc),
        ctx_(ctx),
        method_(method),
        ids_(std::move(ids)),
        missing_is_error_(missing_is_error),
        encoding_(encoding) {
    if (fail) {
      Done(*fail);
      return;
    }
    if (auto st = slot_.Acquire(svc_); !st.ok()) {
      Done(st);
      return;
    }
    if (first) {
      resp_ = std::move(*first);
      this->StartWrite(&resp_);
      return;
    }
    Next();
  }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      Done(Status(StatusCode::CANCELLED, "write failed: the client went away"));
      return;
    }
    Next();
  }
  void OnDone() override {
    delete this;
  }

 private:
  void Next() {
    while (next_ < ids_.size()) {
      if (ctx_->IsCancelled()) return Done(Status(StatusCode::CANCELLED, "cancelled by the client"));
      const size_t i = next_++;
      auto r = svc_->state().store().GetSubmap(ids_[i]);
      if (!r) {
        if (missing_is_error_) return Done(NotFound("ids[" + std::to_string(i) + "] '" + ids_[i] + "': " + r.error()));
        continue;
      }
      resp_.Clear();
      if (auto st = FillSubmap(*r, encoding_, svc_->state().place_config(), resp_.mutable_submap()); !st.ok())
        return Done(st);
      ++sent_;
      this->StartWrite(&resp_);
      return;
    }
    Done(Status::OK);
  }
  void Done(const Status& st) {
    svc_->LogCall(method_, ctx_, st, start_, "sent=" + std::to_string(sent_));
    this->Finish(st);
  }

  MapServiceImpl* svc_;
  grpc::CallbackServerContext* ctx_;
  const char* method_;
  std::vector<std::string> ids_;
  bool missing_is_error_;
  v1::SubmapEncoding encoding_;
  StreamSlot slot_;  // released when the reactor is deleted
  size_t next_ = 0, sent_ = 0;
  Resp resp_;
  MapServiceImpl::Clock::time_point start_ = MapServiceImpl::Clock::now();
};

// Client-streaming ingest: each message is validated, decoded and turned
// into records on a worker, then stored as one transaction; the next read
// starts only after that, so a stream holds at most one batch in memory.
class IngestReactor final : public grpc::ServerReadReactor<v1::IngestSubmapsRequest> {
 public:
  IngestReactor(MapServiceImpl* svc, grpc::CallbackServerContext* ctx, v1::IngestSubmapsResponse* resp)
      : svc_(svc), ctx_(ctx), resp_(resp) {
    if (auto st = slot_.Acquire(svc_); !st.ok()) {
      Done(st);
      return;
    }
    StartRead(&req_);
  }
  void OnReadDone(bool ok) override {
    if (!ok) return Done(Status::OK);  // the client half-closed: everything it sent is stored
    const bool queued = svc_->work().TrySubmit([this] {
      if (ctx_->IsCancelled()) return Done(Status(StatusCode::CANCELLED, "cancelled by the client"));
      auto st = svc_->IngestBatch(req_, resp_);
      if (!st.ok()) return Done(Status(st.error_code(), "message " + std::to_string(messages_) + ": " + st.error_message()));
      ++messages_;
      StartRead(&req_);
    });
    if (!queued) Done(Exhausted("server work queue is full; retry the stream later (ingest is idempotent)"));
  }
  void OnDone() override {
    delete this;
  }

 private:
  void Done(const Status& st) {
    svc_->LogCall("IngestSubmaps", ctx_, st, start_,
                  "stored=" + std::to_string(resp_->stored_ids_size()) +
                      " present=" + std::to_string(resp_->already_present_ids_size()));
    Finish(st);
  }

  MapServiceImpl* svc_;
  grpc::CallbackServerContext* ctx_;
  v1::IngestSubmapsResponse* resp_;
  v1::IngestSubmapsRequest req_;
  StreamSlot slot_;  // released when the reactor is deleted
  int messages_ = 0;
  MapServiceImpl::Clock::time_point start_ = MapServiceImpl::Clock::now();
};

// Client-streaming scan ingest: the server runs the submap builder over the
// stream and stores each submap as it completes. Messages are handled one at
// a time on a worker (the next read starts after), so a stream holds one
// partly reassembled scan plus the builder's window of scans.
class IngestScansReactor final : public grpc::ServerReadReactor<v1::IngestScansRequest> {
 public:
  IngestScansReactor(MapServiceImpl* svc, grpc::CallbackServerContext* ctx, v1::IngestScansResponse* resp)
      : svc_(svc), ctx_(ctx), resp_(resp) {
    if (auto st = slot_.Acquire(svc_); !st.ok()) {
      Done(st);
      return;
    }
    StartRead(&req_);
  }
  void OnReadDone(bool ok) override {
    const bool queued = svc_->work().TrySubmit([this, ok] {
      if (ctx_->IsCancelled()) return Done(Status(StatusCode::CANCELLED, "cancelled by the client"));
      if (!ok) return Done(FinishStream());  // half-closed: complete the look-ahead submaps
      if (auto st = Accept(req_); !st.ok())
        return Done(Status(st.error_code(), "message " + std::to_string(messages_) + ": " + st.error_message()));
      ++messages_;
      StartRead(&req_);
    });
    if (!queued) Done(Exhausted("server work queue is full; retry the stream later (ingest is idempotent)"));
  }
  void OnDone() override {
    delete this;
  }

 private:
  Status Accept(const v1::IngestScansRequest& m) {
    if (session_.empty()) {
      if (auto st = CheckOpenSession(svc_->state().store(), m.session_id(), "session_id"); !st.ok()) return st;
      session_ = m.session_id();
    } else if (m.session_id() != session_) {
      return Invalid("session_id '" + m.session_id() + "' differs from the stream's session '" + session_ +
                     "' (one session per stream)");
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
      auto pose = api::ToPose(m.pose(), "pose");
      if (!pose) return Invalid(pose.error());
      pending_ = true;
      pending_seq_ = m.sequence();
      pending_count_ = count;
      pending_pose_ = *pose;
      pending_time_ns_ = m.time_ns();
      next_chunk_ = 0;
      cloud_ = PointCloud{};
    }
    const uint32_t max_points = svc_->config().max_points_per_cloud;
    auto chunk = api::DecodeCloud(m.cloud(), max_points, "cloud");
    if (!chunk) return Invalid(chunk.error());
    if (cloud_.size() + chunk->size() > max_points)
      return Invalid("cloud: " + scan + " has more than " + std::to_string(max_points) +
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

  Status FinishStream() {
    if (pending_)
      return Invalid("end of stream: chunk_index: scan " + std::to_string(pending_seq_) + " ended after " +
                     std::to_string(next_chunk_) + " of " + std::to_string(pending_count_) + " chunks");
    if (session_.empty()) return Status::OK;  // an empty stream stores nothing
    return svc_->StoreBuiltSubmaps(builder_.Finish(), session_, resp_);
  }

  void Done(const Status& st) {
    svc_->LogCall("IngestScans", ctx_, st, start_,
                  "scans=" + std::to_string(resp_->scans()) + " stored=" + std::to_string(resp_->stored_ids_size()) +
                      " present=" + std::to_string(resp_->already_present_ids_size()));
    Finish(st);
  }

  MapServiceImpl* svc_;
  grpc::CallbackServerContext* ctx_;
  v1::IngestScansResponse* resp_;
  v1::IngestScansRequest req_;
  StreamSlot slot_;  // released when the reactor is deleted
  int messages_ = 0;
  std::string session_;
  SubmapBuilder builder_;  // the tools' defaults, so both paths build the same submaps
  bool have_last_ = false;
  uint64_t last_seq_ = 0;
  // The scan being reassembled from chunks.
  bool pending_ = false;
  uint64_t pending_seq_ = 0;
  uint32_t pending_count_ = 0, next_chunk_ = 0;
  Pose pending_pose_ = Pose::Identity();
  int64_t pending_time_ns_ = 0;
  PointCloud cloud_;
  MapServiceImpl::Clock::time_point start_ = MapServiceImpl::Clock::now();
};

// Bidirectional localization: one scan read, queried on a worker, its
// result written, then the next read. A bad scan yields a result carrying
// the error instead of ending the stream (a vehicle's stream is long-lived).
class LocalizeReactor final : public grpc::ServerBidiReactor<v1::LocalizeRequest, v1::LocalizeResponse> {
 public:
  LocalizeReactor(MapServiceImpl* svc, grpc::CallbackServerContext* ctx) : svc_(svc), ctx_(ctx) {
    if (auto st = slot_.Acquire(svc_); !st.ok()) {
      Done(st);
      return;
    }
    StartRead(&req_);
  }
  void OnReadDone(bool ok) override {
    if (!ok) return Done(Status::OK);
    const bool queued = svc_->work().TrySubmit([this] {
      resp_.Clear();
      auto st = svc_->RunQuery(req_.scan(), ctx_, resp_.mutable_result());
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
    if (!ok) return Done(Status(StatusCode::CANCELLED, "write failed: the client went away"));
    ++results_;
    StartRead(&req_);
  }
  void OnDone() override {
    delete this;
  }

 private:
  void SetError(const Status& st) {
    if (st.ok()) return;
    resp_.mutable_result()->set_error_code(static_cast<int32_t>(st.error_code()));
    resp_.mutable_result()->set_error_message(st.error_message());
  }
  void Done(const Status& st) {
    svc_->LogCall("Localize", ctx_, st, start_, "results=" + std::to_string(results_));
    Finish(st);
  }

  MapServiceImpl* svc_;
  grpc::CallbackServerContext* ctx_;
  v1::LocalizeRequest req_;
  v1::LocalizeResponse resp_;
  StreamSlot slot_;  // released when the reactor is deleted
  size_t results_ = 0;
  MapServiceImpl::Clock::time_point start_ = MapServiceImpl::Clock::now();
};

}  // namespace

MapServiceImpl::MapServiceImpl(const ServerConfig& config, MapState& state, WorkQueue& work)
    : config_(config), state_(state), work_(work) {
  if (auto k = ParseDescriptorKind(config.default_descriptor); k.ok()) default_descriptor_ = *k;
}

void MapServiceImpl::LogCall(const char* method, grpc::CallbackServerContext* ctx, const Status& status,
                             Clock::time_point start, const std::string& detail) const {
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  const auto level = status.ok() ? spdlog::level::info : spdlog::level::warn;
  spdlog::log(level, "call method={} peer={} status={} ms={:.1f}{}{}{}", method, ctx->peer(),
              CodeName(status.error_code()), ms, detail.empty() ? "" : " ", detail,
              status.ok() ? "" : " error=\"" + status.error_message() + "\"");
}

bool MapServiceImpl::AcquireStream() {
  if (streams_.fetch_add(1) >= config_.max_concurrent_streams) {
    streams_.fetch_sub(1);
    return false;
  }
  return true;
}

// Unary calls run `fn` on a worker: store writes fsync and a commit rebuilds
// the index, neither of which may block a gRPC callback thread.
template <class Fn>
grpc::ServerUnaryReactor* MapServiceImpl::Unary(const char* method, grpc::CallbackServerContext* ctx, Fn fn) {
  auto* reactor = ctx->DefaultReactor();
  const auto start = Clock::now();
  auto finish = [this, method, ctx, reactor, start](const Status& st) {
    LogCall(method, ctx, st, start);
    reactor->Finish(st);
  };
  const bool queued = work_.TrySubmit([finish, fn, ctx]() mutable {
    finish(ctx->IsCancelled() ? Status(StatusCode::CANCELLED, "cancelled before it ran") : fn());
  });
  if (!queued) finish(Exhausted("server work queue is full; retry later"));
  return reactor;
}

grpc::ServerUnaryReactor* MapServiceImpl::CreateSession(grpc::CallbackServerContext* ctx,
                                                        const v1::CreateSessionRequest* req,
                                                        v1::CreateSessionResponse* resp) {
  return Unary("CreateSession", ctx, [this, req, resp]() -> Status {
    if (auto st = CheckId(req->id(), "id"); !st.ok()) return st;
    auto existing = state_.store().GetSession(req->id());
    if (existing) {
      if (existing->state == SessionState::kCommitted)
        return Precondition("id: session '" + req->id() + "' is already committed; use a new session id");
      if (existing->name != req->name() || existing->sensor != req->sensor())
        return {StatusCode::ALREADY_EXISTS,
                "id: an open session '" + req->id() + "' exists with a different name or sensor"};
    }
    Session s;
    s.id = req->id();
    s.name = req->name();
    s.sensor = req->sensor();
    auto created = state_.store().CreateSession(s);
    if (!created) return Internal(created.error());
    *resp->mutable_session() = api::FromSession(*created);
    resp->set_resumed(existing.ok());
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::CommitSession(grpc::CallbackServerContext* ctx,
                                                        const v1::CommitSessionRequest* req,
                                                        v1::CommitSessionResponse* resp) {
  return Unary("CommitSession", ctx, [this, req, resp]() -> Status {
    if (auto st = CheckId(req->session_id(), "session_id"); !st.ok()) return st;
    auto& store = state_.store();
    auto s = store.GetSession(req->session_id());
    if (!s) return NotFound("session_id: " + s.error());
    if (auto st = store.CommitSession(req->session_id()); !st) return Internal(st.error());
    // Queryable before we answer: a client that saw the commit succeed can query it.
    auto indexed = state_.Rebuild();
    if (!indexed) return Internal("committed, but rebuilding the index failed: " + indexed.error());
    auto committed = store.GetSession(req->session_id());
    if (!committed) return Internal(committed.error());
    SubmapFilter f;
    f.session_id = req->session_id();
    auto submaps = store.ListSubmaps(f);
    if (!submaps) return Internal(submaps.error());
    *resp->mutable_session() = api::FromSession(*committed);
    resp->set_submap_count(submaps->size());
    resp->set_indexed_submaps(*indexed);
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::AbortSession(grpc::CallbackServerContext* ctx,
                                                       const v1::AbortSessionRequest* req, v1::AbortSessionResponse*) {
  return Unary("AbortSession", ctx, [this, req]() -> Status {
    if (auto st = CheckOpenSession(state_.store(), req->session_id(), "session_id"); !st.ok()) return st;
    if (auto st = state_.store().AbortSession(req->session_id()); !st) return Internal(st.error());
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::ListSessions(grpc::CallbackServerContext* ctx,
                                                       const v1::ListSessionsRequest*, v1::ListSessionsResponse* resp) {
  return Unary("ListSessions", ctx, [this, resp]() -> Status {
    auto sessions = state_.store().ListSessions();
    if (!sessions) return Internal(sessions.error());
    for (const auto& s : *sessions) *resp->add_sessions() = api::FromSession(s);
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::DeleteSession(grpc::CallbackServerContext* ctx,
                                                        const v1::DeleteSessionRequest* req, v1::DeleteSessionResponse*) {
  return Unary("DeleteSession", ctx, [this, req]() -> Status {
    if (auto st = CheckId(req->session_id(), "session_id"); !st.ok()) return st;
    auto s = state_.store().GetSession(req->session_id());
    if (!s) return NotFound("session_id: " + s.error());
    if (auto st = state_.store().DeleteSession(req->session_id()); !st) return Internal(st.error());
    // A committed session's submaps were in the index: drop them from it.
    if (s->state == SessionState::kCommitted)
      if (auto indexed = state_.Rebuild(); !indexed)
        return Internal("deleted, but rebuilding the index failed: " + indexed.error());
    return Status::OK;
  });
}

Status MapServiceImpl::IngestBatch(const v1::IngestSubmapsRequest& req, v1::IngestSubmapsResponse* resp) {
  if (req.submaps_size() == 0) return Invalid("submaps is empty");
  if (req.submaps_size() > config_.max_submaps_per_message)
    return Invalid("submaps has " + std::to_string(req.submaps_size()) + " entries, over the limit of " +
                   std::to_string(config_.max_submaps_per_message) + " per message; send smaller batches");
  MapStore& store = state_.store();
  std::vector<SubmapRecord> batch;
  std::vector<std::string> present;
  std::set<std::string> ids, open_sessions;
  const std::vector<double> estimated_yaw = EstimateTravelYaws(req);
  for (int i = 0; i < req.submaps_size(); ++i) {
    const v1::Submap& s = req.submaps(i);
    const std::string field = "submaps[" + std::to_string(i) + "]";
    if (auto st = CheckId(s.id(), field + ".id"); !st.ok()) return st;
    if (!ids.insert(s.id()).second) return Invalid(field + ".id '" + s.id() + "' appears twice in this message");
    if (!open_sessions.count(s.session_id())) {
      if (auto st = CheckOpenSession(store, s.session_id(), field + ".session_id"); !st.ok()) return st;
      open_sessions.insert(s.session_id());
    }
    if (s.images_size() > 0) return {StatusCode::UNIMPLEMENTED, field + ".images: camera images are not supported yet"};
    if (!s.has_origin()) return Invalid(field + ".origin is missing");
    auto origin = api::ToPose(s.origin(), field + ".origin");
    if (!origin) return Invalid(origin.error());
    if (!s.has_geometry()) return Invalid(field + ".geometry is missing");
    if (s.has_travel_yaw_rad() && !std::isfinite(s.travel_yaw_rad()))
      return Invalid(field + ".travel_yaw_rad must be a finite angle in radians");
    // The sender's own latent cloud: stored instead of encoding the geometry
    // here, once checked against it (ComputeSubmapDescriptors). Like
    // reference_scan_features, ignored by a server without a learned model.
    std::optional<GivenLatent> given;
    if (s.learned_features_size() > 1)
      return Invalid(field + ".learned_features has " + std::to_string(s.learned_features_size()) +
                     " entries; send one (kind '" + api::kLatentFeaturesKind + "') or none");
    if (s.learned_features_size() == 1 && state_.place_config().learned) {
      auto checked = api::CheckedLatent(s.learned_features(0), *state_.place_config().learned,
                                        field + ".learned_features[0]");
      if (!checked) return Invalid(checked.error());
      given = GivenLatent{std::move(checked->latent), checked->leveling.cast<float>()};
    }
    // Travel yaw: as sent, else the one the sent latent carries (a submap
    // copied from another server), else estimated from the batch.
    const double travel_yaw = s.has_travel_yaw_rad() ? s.travel_yaw_rad()
                              : given                ? given->latent.travel_yaw_rad
                                                     : estimated_yaw[i];

    // The blob to store: Draco bytes as sent, or raw points encoded here.
    std::string blob;
    std::optional<PointCloud> cloud;
    if (s.geometry().has_draco()) {
      blob = s.geometry().draco().blob();
    } else {
      auto raw = api::DecodeCloud(s.geometry(), config_.max_points_per_cloud, field + ".geometry");
      if (!raw) return Invalid(raw.error());
      auto encoded = EncodeDraco(*raw);
      if (!encoded) return Invalid(field + ".geometry: " + encoded.error());
      blob = std::move(encoded).value();
      cloud = std::move(raw).value();
    }

    // Idempotency without recomputing descriptors: an identical re-send is
    // recognised from the stored record; a different one is refused.
    if (auto existing = store.GetSubmap(s.id(), /*include_uncommitted=*/true); existing.ok()) {
      if (existing->meta.session_id == s.session_id() && existing->geometry == blob &&
          existing->meta.time_ns == s.time_ns() && SamePose(existing->meta.origin, *origin)) {
        present.push_back(s.id());
        continue;
      }
      return {StatusCode::ALREADY_EXISTS,
              field + ".id: a different submap is already stored as '" + s.id() + "' (ids are immutable)"};
    }

    if (!cloud) {
      auto decoded = api::DecodeCloud(s.geometry(), config_.max_points_per_cloud, field + ".geometry");
      if (!decoded) return Invalid(decoded.error());
      cloud = std::move(decoded).value();
    }
    if (cloud->size() < kMinScanPoints)
      return Invalid(field + ".geometry has " + std::to_string(cloud->size()) + " points; at least " +
                     std::to_string(kMinScanPoints) + " are needed");
    auto desc = ComputeSubmapDescriptors(*cloud, state_.place_config(), travel_yaw, nullptr, given ? &*given : nullptr);
    if (!desc) {
      const bool latent = desc.error().rfind(kGivenLatentError, 0) == 0;
      return Invalid(field + (latent ? ".learned_features[0]: " + desc.error().substr(std::strlen(kGivenLatentError))
                                     : ".geometry: " + desc.error()));
    }
    if (s.has_reference_scan_features() && state_.place_config().learned) {
      auto ref = ReferenceScanDescriptor(s.reference_scan_features(), *state_.place_config().learned, travel_yaw,
                                         field + ".reference_scan_features");
      if (!ref) return Invalid(ref.error());
      desc->descriptors[kRetrieverScanKind] = std::move(ref).value();
    }

    SubmapRecord r;
    r.meta.id = s.id();
    r.meta.session_id = s.session_id();
    r.meta.origin = *origin;
    r.meta.bounds_map = MapBounds(Bounds(*cloud), *origin);
    r.meta.point_count = cloud->size();
    r.meta.time_ns = s.time_ns();
    r.geometry = std::move(blob);
    r.descriptors = std::move(desc->descriptors);
    r.local_features = std::move(desc->local_features);
    batch.push_back(std::move(r));
  }
  if (!batch.empty()) {
    auto outcomes = store.PutSubmaps(batch);
    if (!outcomes) return Internal(outcomes.error());
    for (size_t i = 0; i < batch.size(); ++i)
      ((*outcomes)[i] == PutOutcome::kStored ? resp->add_stored_ids() : resp->add_already_present_ids())
          ->assign(batch[i].meta.id);
  }
  for (auto& id : present) resp->add_already_present_ids(std::move(id));
  return Status::OK;
}

grpc::ServerReadReactor<v1::IngestSubmapsRequest>* MapServiceImpl::IngestSubmaps(grpc::CallbackServerContext* ctx,
                                                                                 v1::IngestSubmapsResponse* resp) {
  return new IngestReactor(this, ctx, resp);
}

Status MapServiceImpl::StoreBuiltSubmaps(const std::vector<BuiltSubmap>& built, const std::string& session_id,
                                         v1::IngestScansResponse* resp) {
  if (built.empty()) return Status::OK;
  MapStore& store = state_.store();
  std::vector<SubmapRecord> batch;
  for (const BuiltSubmap& b : built) {
    const std::string id = SubmapId(session_id, b.sequence);
    if (b.cloud.size() < kMinScanPoints)
      return Invalid("cloud: submap '" + id + "' built from the scans has " + std::to_string(b.cloud.size()) +
                     " points; at least " + std::to_string(kMinScanPoints) + " are needed");
    // A re-sent stream rebuilds the same submaps: recognise them from the
    // stored record before paying for descriptors.
    if (auto existing = store.GetSubmap(id, /*include_uncommitted=*/true); existing.ok()) {
      auto plain = MakeSubmapRecord(b, session_id, DracoEncodeConfig{});
      if (!plain) return Internal(plain.error());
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
  if (!outcomes) return Internal(outcomes.error());
  for (size_t i = 0; i < batch.size(); ++i)
    ((*outcomes)[i] == PutOutcome::kStored ? resp->add_stored_ids() : resp->add_already_present_ids())
        ->assign(batch[i].meta.id);
  return Status::OK;
}

grpc::ServerReadReactor<v1::IngestScansRequest>* MapServiceImpl::IngestScans(grpc::CallbackServerContext* ctx,
                                                                             v1::IngestScansResponse* resp) {
  return new IngestScansReactor(this, ctx, resp);
}

Status MapServiceImpl::RunQuery(const v1::Scan& scan, grpc::CallbackServerContext* ctx, v1::LocalizationResult* out) {
  const auto t0 = Clock::now();
  out->set_sequence(scan.sequence());
  if (ctx->IsCancelled()) return {StatusCode::CANCELLED, "cancelled by the client"};
  if (scan.images_size() > 0) return {StatusCode::UNIMPLEMENTED, "scan.images: camera queries are not supported yet"};
  if (scan.top_k() > kMaxTopK)
    return Invalid("scan.top_k is " + std::to_string(scan.top_k()) + ", over the limit of " + std::to_string(kMaxTopK));
  PlaceQuery q;
  switch (scan.descriptor_kind()) {
    case v1::DESCRIPTOR_KIND_UNSPECIFIED: break;
    case v1::DESCRIPTOR_KIND_SCAN_CONTEXT: q.options.descriptor = DescriptorKind::kScanContext; break;
    case v1::DESCRIPTOR_KIND_RETRIEVER: q.options.descriptor = DescriptorKind::kRetriever; break;
    case v1::DESCRIPTOR_KIND_FUSION: q.options.descriptor = DescriptorKind::kFusion; break;
    default: return Invalid("scan.descriptor_kind " + std::to_string(scan.descriptor_kind()) + " is not a known DescriptorKind");
  }
  if (!q.options.descriptor) q.options.descriptor = default_descriptor_;  // still unset: auto, chosen with the map
  const bool wants_learned = q.options.descriptor && *q.options.descriptor != DescriptorKind::kScanContext;
  if ((wants_learned || scan.has_learned_features()) && !state_.place_config().learned)
    return Precondition("the query needs the learned path, but this server runs without a learned model; "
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
  if (scan.has_learned_features()) {
    const auto& lf = scan.learned_features();
    if (scan.has_cloud()) return Invalid("scan: give cloud or learned_features, not both");
    const LearnedModel& learned = *state_.place_config().learned;
    auto checked = api::CheckedLatent(lf, learned, "scan.learned_features");
    if (!checked) return Invalid(checked.error());
    const auto& model = learned.config;
    if (checked->latent.size() * model.fold * model.fold > config_.max_points_per_cloud)
      return Invalid("scan.learned_features.data decodes to more than max_points_per_cloud points");
    LatentQuery lq;
    lq.latent = std::move(checked->latent);
    lq.leveling = checked->leveling;
    q.latent = std::move(lq);
  } else {
    auto cloud = api::DecodeCloud(scan.cloud(), config_.max_points_per_cloud, "scan.cloud");
    if (!cloud) return Invalid(cloud.error());
    if (cloud->size() < kMinScanPoints)
      return Invalid("scan.cloud has " + std::to_string(cloud->size()) + " points; at least " +
                     std::to_string(kMinScanPoints) + " are needed");
    q.scan = std::move(cloud).value();
  }
  const double decode_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();

  auto map = state_.place_map();
  if (!map) return {StatusCode::UNAVAILABLE, "the index is still loading; retry when health reports SERVING"};
  if (map->size() == 0) return Precondition("the map has no committed submaps; ingest and commit a session first");
  if ((wants_learned || q.latent) && map->retriever_index().size() == 0)
    return Precondition("the map has no Retriever descriptors: its submaps were ingested without a learned model; "
                        "re-ingest with --learned-model or ask for descriptor SCAN_CONTEXT with a point cloud");
  if (!q.options.descriptor)
    q.options.descriptor = map->retriever_complete() ? DescriptorKind::kFusion : DescriptorKind::kScanContext;
  auto r = cairn::Localize(*map, q, localizer_);
  if (!r) return Internal(r.error());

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
  }
  auto* t = out->mutable_timing();
  t->set_decode_ms(decode_ms);
  t->set_descriptor_ms(r->times.descriptor_ms);
  t->set_retrieval_ms(r->times.retrieval_ms);
  t->set_verification_ms(r->times.verification_ms);
  t->set_pose_ms(r->times.pose_ms);
  t->set_server_total_ms(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  return Status::OK;
}

grpc::ServerUnaryReactor* MapServiceImpl::QueryPlace(grpc::CallbackServerContext* ctx, const v1::QueryPlaceRequest* req,
                                                     v1::QueryPlaceResponse* resp) {
  return Unary("QueryPlace", ctx, [this, ctx, req, resp]() -> Status {
    if (!req->has_scan()) return Invalid("scan is missing");
    return RunQuery(req->scan(), ctx, resp->mutable_result());
  });
}

grpc::ServerBidiReactor<v1::LocalizeRequest, v1::LocalizeResponse>* MapServiceImpl::Localize(
    grpc::CallbackServerContext* ctx) {
  return new LocalizeReactor(this, ctx);
}

grpc::ServerWriteReactor<v1::GetSubmapsResponse>* MapServiceImpl::GetSubmaps(grpc::CallbackServerContext* ctx,
                                                                             const v1::GetSubmapsRequest* req) {
  std::optional<Status> fail;
  if (req->ids_size() == 0) fail = Invalid("ids is empty");
  if (req->ids_size() > config_.max_ids_per_request)
    fail = Invalid("ids has " + std::to_string(req->ids_size()) + " entries, over the limit of " +
                   std::to_string(config_.max_ids_per_request));
  for (int i = 0; !fail && i < req->ids_size(); ++i)
    if (auto st = CheckId(req->ids(i), "ids[" + std::to_string(i) + "]"); !st.ok()) fail = st;
  if (auto st = CheckEncoding(req->encoding(), "encoding"); !fail && !st.ok()) fail = st;
  return new SubmapWriter<v1::GetSubmapsResponse>(this, ctx, "GetSubmaps", {req->ids().begin(), req->ids().end()},
                                                  std::nullopt, /*missing_is_error=*/true, req->encoding(), fail);
}

grpc::ServerWriteReactor<v1::GetRegionResponse>* MapServiceImpl::GetRegion(grpc::CallbackServerContext* ctx,
                                                                           const v1::GetRegionRequest* req) {
  auto fail = [&](const Status& st) {
    return new SubmapWriter<v1::GetRegionResponse>(this, ctx, "GetRegion", {}, std::nullopt, false,
                                                   v1::SUBMAP_ENCODING_DRACO, st);
  };
  if (auto st = CheckEncoding(req->encoding(), "encoding"); !st.ok()) return fail(st);
  if (req->held_ids_size() > config_.max_ids_per_request)
    return fail(Invalid("held_ids has " + std::to_string(req->held_ids_size()) + " entries, over the limit of " +
                        std::to_string(config_.max_ids_per_request)));
  Aabb box;
  std::optional<Eigen::Vector3d> circle;  // x, y, radius
  if (req->has_circle()) {
    const auto& c = req->circle();
    if (!Finite(c.center_x_m()) || !Finite(c.center_y_m()))
      return fail(Invalid("circle has a NaN or infinite center"));
    if (!Finite(c.radius_m()) || c.radius_m() <= 0 || c.radius_m() > config_.max_region_radius_m)
      return fail(Invalid("circle.radius_m must be in (0, " + std::to_string(config_.max_region_radius_m) + "]"));
    circle = Eigen::Vector3d(c.center_x_m(), c.center_y_m(), c.radius_m());
    box.min = Eigen::Vector3f(c.center_x_m() - c.radius_m(), c.center_y_m() - c.radius_m(), 0.f);
    box.max = Eigen::Vector3f(c.center_x_m() + c.radius_m(), c.center_y_m() + c.radius_m(), 0.f);
  } else if (req->has_box()) {
    const auto& b = req->box();
    const double v[4] = {b.min_m().x(), b.min_m().y(), b.max_m().x(), b.max_m().y()};
    for (double x : v)
      if (!Finite(x)) return fail(Invalid("box has a NaN or infinite coordinate"));
    if (v[0] > v[2] || v[1] > v[3]) return fail(Invalid("box.min_m must not exceed box.max_m in x or y"));
    if (std::hypot(v[2] - v[0], v[3] - v[1]) > 2 * config_.max_region_radius_m)
      return fail(Invalid("box is larger than the region limit (diagonal " +
                          std::to_string(2 * config_.max_region_radius_m) + " m)"));
    box.min = Eigen::Vector3f(v[0], v[1], 0.f);
    box.max = Eigen::Vector3f(v[2], v[3], 0.f);
  } else {
    return fail(Invalid("area is missing (set circle or box)"));
  }
  SubmapFilter filter;
  filter.intersects = box;
  auto listed = state_.store().ListSubmaps(filter);
  if (!listed) return fail(Internal(listed.error()));
  std::set<std::string> region;
  for (const Submap& s : *listed)
    if (!circle || DistanceXY(s.bounds_map, circle->x(), circle->y()) <= circle->z()) region.insert(s.id);
  const std::set<std::string> held(req->held_ids().begin(), req->held_ids().end());
  v1::GetRegionResponse first;
  for (const auto& id : held)
    if (!region.count(id)) first.add_drop_ids(id);
  std::vector<std::string> fresh;
  for (const auto& id : region)
    if (!held.count(id)) fresh.push_back(id);
  first.set_new_count(static_cast<uint32_t>(fresh.size()));
  return new SubmapWriter<v1::GetRegionResponse>(this, ctx, "GetRegion", std::move(fresh), std::move(first), false,
                                                 req->encoding());
}

grpc::ServerUnaryReactor* MapServiceImpl::GetMapInfo(grpc::CallbackServerContext* ctx, const v1::GetMapInfoRequest*,
                                                     v1::GetMapInfoResponse* resp) {
  return Unary("GetMapInfo", ctx, [this, resp]() -> Status {
    auto& store = state_.store();
    auto summary = store.Summary();
    if (!summary) return Internal(summary.error());
    auto sessions = store.ListSessions();
    if (!sessions) return Internal(sessions.error());
    auto submaps = store.ListSubmaps();
    if (!submaps) return Internal(submaps.error());
    for (const auto& s : *sessions) *resp->add_sessions() = api::FromSession(s);
    resp->set_submap_count(summary->submaps);
    if (!submaps->empty()) {
      Aabb extent = submaps->front().bounds_map;
      for (const auto& s : *submaps) {
        extent.min = extent.min.cwiseMin(s.bounds_map.min);
        extent.max = extent.max.cwiseMax(s.bounds_map.max);
      }
      *resp->mutable_extent() = api::FromAabb(extent);
    }
    for (const auto& k : summary->descriptor_kinds) resp->add_descriptor_kinds(k);
    resp->set_store_bytes(summary->file_bytes);
    resp->set_point_count(summary->points);
    resp->set_geometry_bytes(summary->geometry_bytes);
    auto map = state_.place_map();
    resp->set_indexed_submaps(map ? map->size() : 0);
    return Status::OK;
  });
}

}  // namespace cairn::server

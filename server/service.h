#pragma once
// cairn.v1.MapService on gRPC's callback API. Heavy work runs on a bounded
// WorkQueue; streaming calls are capped by a counter; every call logs one
// line (method, peer, status, duration) when it finishes.
//
// The RPCs live by concern: service.cpp (sessions, map info, logging),
// ingest_service.cpp (IngestSubmaps, IngestSubmapsAcked, IngestScans),
// query_service.cpp (QueryPlace, Localize), fetch_service.cpp (GetSubmaps,
// GetRegion). Reactor scaffolding shared by the streams: reactors.h.
#include <atomic>
#include <chrono>
#include <optional>
#include <type_traits>
#include <grpcpp/grpcpp.h>

#include "api/convert.h"
#include "cairn/v1/cairn.grpc.pb.h"
#include "localize/camera_localizer.h"
#include "localize/localizer.h"
#include "localize/stream_check.h"
#include "map/submap_builder.h"
#include "server/auth.h"
#include "server/config.h"
#include "server/map_state.h"
#include "server/metrics.h"
#include "server/status.h"
#include "server/work_queue.h"

namespace cairn::server {

// Localize() needs this many points after thinning to say anything: a
// smaller scan or submap is the client's error, checked before the work.
inline constexpr size_t kMinCloudPoints = 100;

// The session must exist (NOT_FOUND) and be open (FAILED_PRECONDITION).
grpc::Status CheckOpenSession(MapStore& store, const std::string& id, const std::string& field);
// FAILED_PRECONDITION on a read replica: writes go to a server on the primary.
grpc::Status CheckWritable(const MapStore& store);

class MapServiceImpl final : public v1::MapService::CallbackService {
 public:
  // `query_work` runs QueryPlace and Localize; `store_work` everything that
  // waits on the store.
  MapServiceImpl(const ServerConfig& config, MapState& state, WorkQueue& query_work, WorkQueue& store_work,
                 Authorizer& auth, Metrics& metrics);

  grpc::ServerUnaryReactor* CreateSession(grpc::CallbackServerContext* ctx, const v1::CreateSessionRequest* req,
                                          v1::CreateSessionResponse* resp) override;
  grpc::ServerUnaryReactor* CommitSession(grpc::CallbackServerContext* ctx, const v1::CommitSessionRequest* req,
                                          v1::CommitSessionResponse* resp) override;
  grpc::ServerUnaryReactor* AbortSession(grpc::CallbackServerContext* ctx, const v1::AbortSessionRequest* req,
                                         v1::AbortSessionResponse* resp) override;
  grpc::ServerUnaryReactor* ListSessions(grpc::CallbackServerContext* ctx, const v1::ListSessionsRequest* req,
                                         v1::ListSessionsResponse* resp) override;
  grpc::ServerUnaryReactor* DeleteSession(grpc::CallbackServerContext* ctx, const v1::DeleteSessionRequest* req,
                                          v1::DeleteSessionResponse* resp) override;
  grpc::ServerReadReactor<v1::IngestSubmapsRequest>* IngestSubmaps(grpc::CallbackServerContext* ctx,
                                                                   v1::IngestSubmapsResponse* resp) override;
  grpc::ServerBidiReactor<v1::IngestSubmapsRequest, v1::IngestSubmapsAck>* IngestSubmapsAcked(
      grpc::CallbackServerContext* ctx) override;
  grpc::ServerReadReactor<v1::IngestScansRequest>* IngestScans(grpc::CallbackServerContext* ctx,
                                                               v1::IngestScansResponse* resp) override;
  grpc::ServerUnaryReactor* QueryPlace(grpc::CallbackServerContext* ctx, const v1::QueryPlaceRequest* req,
                                       v1::QueryPlaceResponse* resp) override;
  grpc::ServerBidiReactor<v1::LocalizeRequest, v1::LocalizeResponse>* Localize(
      grpc::CallbackServerContext* ctx) override;
  grpc::ServerWriteReactor<v1::GetSubmapsResponse>* GetSubmaps(grpc::CallbackServerContext* ctx,
                                                               const v1::GetSubmapsRequest* req) override;
  grpc::ServerWriteReactor<v1::GetRegionResponse>* GetRegion(grpc::CallbackServerContext* ctx,
                                                             const v1::GetRegionRequest* req) override;
  grpc::ServerUnaryReactor* GetMapInfo(grpc::CallbackServerContext* ctx, const v1::GetMapInfoRequest* req,
                                       v1::GetMapInfoResponse* resp) override;

  // Used by the stream reactors.
  using Clock = std::chrono::steady_clock;
  // One line per finished call. A call the client cancelled (or that lost
  // its client) is logged CANCELLED whatever status it was finished with.
  // `caller` is who the call was authorized as (anonymous before that).
  void LogCall(const char* method, grpc::CallbackServerContext* ctx, const Caller& caller, const grpc::Status& status,
               Clock::time_point start, const std::string& detail = {}) const;
  // One IngestSubmaps message: validated, described and stored as one
  // transaction; ids land in `stored` / `present`.
  grpc::Status IngestBatch(const v1::IngestSubmapsRequest& req, const Caller& caller,
                           google::protobuf::RepeatedPtrField<std::string>* stored,
                           google::protobuf::RepeatedPtrField<std::string>* present);
  // Two steps of one validated submap of such a message, into its record;
  // IngestBatch runs each side by side (ingest_threads): the geometry
  // decoded with the blob to store (and a sent latent checked), then the
  // descriptors.
  struct IngestItem;
  grpc::Status DecodeGeometry(const v1::Submap& s, const api::WireLimits& wire, IngestItem* item) const;
  grpc::Status ComputeDescriptors(const v1::Submap& s, const api::WireLimits& wire, IngestItem* item) const;
  // Stores submaps built from an IngestScans stream (one store transaction);
  // identical ones already stored are reported as present.
  grpc::Status StoreBuiltSubmaps(const std::vector<BuiltSubmap>& built, const std::string& session_id,
                                 v1::IngestScansResponse* resp);
  // `scan` null: the request carried none (INVALID_ARGUMENT "scan is missing").
  // stream: the Localize stream's track (nullptr for QueryPlace).
  grpc::Status RunQuery(const v1::Scan* scan, uint64_t sequence, grpc::CallbackServerContext* ctx, StreamTrack* stream,
                        v1::LocalizationResult* out);
  bool AcquireStream();
  void ReleaseStream() { streams_.fetch_sub(1); }
  WorkQueue& query_work() { return query_work_; }
  WorkQueue& store_work() { return store_work_; }
  // Credentials, role and rate limit of the call (auth.h).
  grpc::Status Authorize(grpc::CallbackServerContext* ctx, const char* method, Caller* caller) {
    auto st = auth_.Authorize(ctx, method, caller);
    if (st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) metrics_.RateLimited();
    return st;
  }
  // StoreError / NotFoundOrUnavailable (status.h), counted in the metrics.
  template <class R>
  grpc::Status StoreFailed(const R& r, const std::string& prefix = {}) {
    metrics_.StoreError();
    return StoreError(r, prefix);
  }
  template <class R>
  grpc::Status NotFoundOrStoreFailed(const R& r, const std::string& prefix) {
    if (r.retryable()) metrics_.StoreError();
    return NotFoundOrUnavailable(r, prefix);
  }
  Metrics& metrics() { return metrics_; }
  int open_streams() const { return streams_.load(); }
  MapState& state() { return state_; }
  const ServerConfig& config() const { return config_; }
  // What this server accepts from a peer (ServerConfig's limits).
  api::WireLimits limits() const;
  // A request's platform profile by name; empty: the server's default_platform.
  Result<PlatformProfile> PlatformNamed(const std::string& name) const;

 private:
  // Runs `fn` (returning grpc::Status) on a worker: store writes fsync and a
  // commit rebuilds the index, neither of which may block a gRPC thread.
  template <class Fn>
  grpc::ServerUnaryReactor* Unary(const char* method, grpc::CallbackServerContext* ctx, WorkQueue& queue, Fn fn) {
    auto* reactor = ctx->DefaultReactor();
    const auto start = Clock::now();
    Caller caller;
    const grpc::Status admitted = Authorize(ctx, method, &caller);
    auto finish = [this, method, ctx, reactor, start, caller](const grpc::Status& st) {
      LogCall(method, ctx, caller, st, start);
      reactor->Finish(st);
    };
    if (!admitted.ok()) {
      finish(admitted);
      return reactor;
    }
    const bool queued = queue.TrySubmit([finish, fn, ctx, caller]() mutable {
      if (ctx->IsCancelled()) return finish(Cancelled("cancelled before it ran"));
      if constexpr (std::is_invocable_v<Fn&, const Caller&>)
        finish(fn(caller));
      else
        finish(fn());
    });
    if (!queued) finish(Exhausted("server work queue is full; retry later"));
    return reactor;
  }

  const ServerConfig config_;
  MapState& state_;
  WorkQueue& query_work_;
  WorkQueue& store_work_;
  Authorizer& auth_;
  Metrics& metrics_;
  LocalizerConfig localizer_;
  CameraLocalizerConfig camera_localizer_;
  std::optional<DescriptorKind> default_descriptor_;  // unset: auto (see ServerConfig)
  PlatformProfile platform_;                          // of queries that name none
  std::atomic<int> streams_{0};
};

}  // namespace cairn::server

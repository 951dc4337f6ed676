#pragma once
// cairn.v1.MapService on gRPC's callback API. Heavy work runs on a bounded
// WorkQueue; streaming calls are capped by a counter; every call logs one
// line (method, peer, status, duration) when it finishes.
#include <atomic>
#include <chrono>
#include <optional>
#include <grpcpp/grpcpp.h>

#include "cairn/v1/cairn.grpc.pb.h"
#include "localize/localizer.h"
#include "map/submap_builder.h"
#include "server/config.h"
#include "server/map_state.h"
#include "server/work_queue.h"

namespace cairn::server {

class MapServiceImpl final : public v1::MapService::CallbackService {
 public:
  MapServiceImpl(const ServerConfig& config, MapState& state, WorkQueue& work);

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

  // Used by the stream reactors (service.cpp).
  using Clock = std::chrono::steady_clock;
  void LogCall(const char* method, grpc::CallbackServerContext* ctx, const grpc::Status& status,
               Clock::time_point start, const std::string& detail = {}) const;
  grpc::Status IngestBatch(const v1::IngestSubmapsRequest& req, v1::IngestSubmapsResponse* resp);
  // Stores submaps built from an IngestScans stream (one store transaction);
  // identical ones already stored are reported as present.
  grpc::Status StoreBuiltSubmaps(const std::vector<BuiltSubmap>& built, const std::string& session_id,
                                 v1::IngestScansResponse* resp);
  grpc::Status RunQuery(const v1::Scan& scan, grpc::CallbackServerContext* ctx, v1::LocalizationResult* out);
  bool AcquireStream();
  void ReleaseStream() { streams_.fetch_sub(1); }
  WorkQueue& work() { return work_; }
  MapState& state() { return state_; }
  const ServerConfig& config() const { return config_; }

 private:
  template <class Fn>
  grpc::ServerUnaryReactor* Unary(const char* method, grpc::CallbackServerContext* ctx, Fn fn);

  const ServerConfig config_;
  MapState& state_;
  WorkQueue& work_;
  LocalizerConfig localizer_;
  std::optional<DescriptorKind> default_descriptor_;  // unset: auto (see ServerConfig)
  std::atomic<int> streams_{0};
};

}  // namespace cairn::server

// Sessions, map info, call logging and admission.
#include "server/service.h"

#include <cstdio>

#include "server/log_format.h"

#include <spdlog/spdlog.h>

namespace cairn::server {

using grpc::Status;
using grpc::StatusCode;

Status CheckOpenSession(MapStore& store, const std::string& id, const std::string& field) {
  if (auto st = CheckId(id, field); !st.ok()) return st;
  auto s = store.GetSession(id);
  if (!s) return NotFoundOrUnavailable(s, field + ": ");
  if (s->state == SessionState::kCommitted)
    return Precondition(field + ": session '" + id + "' is committed and cannot be written to; use a new session");
  return Status::OK;
}

Status CheckWritable(const MapStore& store) {
  if (!store.read_only()) return Status::OK;
  return Precondition(
      "this server's store is a read-only replica (PostgreSQL hot standby): it serves queries and fetches; send "
      "sessions and ingest to a server on the primary");
}

MapServiceImpl::MapServiceImpl(const ServerConfig& config, MapState& state, WorkQueue& query_work,
                               WorkQueue& store_work, Authorizer& auth, Metrics& metrics)
    : config_(config),
      state_(state),
      query_work_(query_work),
      store_work_(store_work),
      auth_(auth),
      metrics_(metrics) {
  if (auto k = ParseDescriptorKind(config.default_descriptor); k.ok()) default_descriptor_ = *k;
  if (auto p = PlatformPreset(config.default_platform); p.ok()) platform_ = *p;
}

api::WireLimits MapServiceImpl::limits() const {
  api::WireLimits l;
  l.max_points = config_.max_points_per_cloud;
  l.max_coordinate_m = config_.max_coordinate_m;
  l.max_translation_m = config_.max_translation_m;
  return l;
}

void MapServiceImpl::LogCall(const char* method, grpc::CallbackServerContext* ctx, const Caller& caller,
                             const Status& status, Clock::time_point start, const std::string& detail) const {
  // A stream whose client vanished ends as if it finished normally (the read
  // fails); the cancellation is what happened.
  const Status st = status.ok() && ctx->IsCancelled() ? Cancelled("the client cancelled or went away") : status;
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  metrics_.CallFinished(method, CodeName(st.error_code()), ms / 1000.0);
  const auto level = st.ok() ? spdlog::level::info : spdlog::level::warn;
  if (config_.log_format == "json") {
    char num[32];
    std::snprintf(num, sizeof num, "%.1f", ms);
    spdlog::log(level, "{{\"call\":{},\"peer\":{},\"caller\":{},\"role\":\"{}\",\"status\":\"{}\",\"ms\":{}{}{}}}",
                JsonString(method), JsonString(ctx->peer()), JsonString(caller.identity), RoleName(caller.role),
                CodeName(st.error_code()), num, JsonFields(detail),
                st.ok() ? "" : ",\"error\":" + JsonString(st.error_message()));
    return;
  }
  spdlog::log(level, "call method={} peer=\"{}\" caller=\"{}\" role={} status={} ms={:.1f}{}{}{}", method,
              EscapeLogField(ctx->peer()), EscapeLogField(caller.identity), RoleName(caller.role),
              CodeName(st.error_code()), ms, detail.empty() ? "" : " ", detail,
              st.ok() ? "" : " error=\"" + EscapeLogField(st.error_message()) + "\"");
}

bool MapServiceImpl::AcquireStream() {
  if (streams_.fetch_add(1) >= config_.max_concurrent_streams) {
    streams_.fetch_sub(1);
    return false;
  }
  return true;
}

grpc::ServerUnaryReactor* MapServiceImpl::CreateSession(grpc::CallbackServerContext* ctx,
                                                        const v1::CreateSessionRequest* req,
                                                        v1::CreateSessionResponse* resp) {
  return Unary("CreateSession", ctx, store_work_, [this, req, resp](const Caller& caller) -> Status {
    if (auto st = CheckWritable(state_.store()); !st.ok()) return st;
    if (auto st = CheckId(req->id(), "id"); !st.ok()) return st;
    if (auto st = CheckSessionScope(caller, req->id(), "id"); !st.ok()) return st;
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
    if (!created) return StoreFailed(created);
    *resp->mutable_session() = api::FromSession(*created);
    resp->set_resumed(existing.ok());
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::CommitSession(grpc::CallbackServerContext* ctx,
                                                        const v1::CommitSessionRequest* req,
                                                        v1::CommitSessionResponse* resp) {
  return Unary("CommitSession", ctx, store_work_, [this, req, resp](const Caller& caller) -> Status {
    if (auto st = CheckWritable(state_.store()); !st.ok()) return st;
    if (auto st = CheckId(req->session_id(), "session_id"); !st.ok()) return st;
    if (auto st = CheckSessionScope(caller, req->session_id(), "session_id"); !st.ok()) return st;
    auto& store = state_.store();
    auto s = store.GetSession(req->session_id());
    if (!s) return NotFoundOrStoreFailed(s, "session_id: ");
    if (auto st = store.CommitSession(req->session_id()); !st) return StoreFailed(st);
    // Queryable before we answer: a client that saw the commit succeed can
    // query it. Only the new submaps are indexed (and any another server
    // committed meanwhile).
    // The store going away between the commit and the index update is
    // UNAVAILABLE: a retried commit is a no-op that updates the index.
    if (auto added = state_.Refresh(); !added)
      return added.retryable() ? StoreFailed(added, "committed, but the index update could not read the store: ")
                               : Internal("committed, but updating the index failed: " + added.error());
    auto committed = store.GetSession(req->session_id());
    if (!committed) return StoreFailed(committed);
    SubmapFilter f;
    f.session_id = req->session_id();
    auto submaps = store.ListSubmaps(f);
    if (!submaps) return StoreFailed(submaps);
    *resp->mutable_session() = api::FromSession(*committed);
    resp->set_submap_count(submaps->size());
    {
      auto map = state_.place_map();
      resp->set_indexed_submaps(map ? map->size() : 0);
    }
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::AbortSession(grpc::CallbackServerContext* ctx,
                                                       const v1::AbortSessionRequest* req, v1::AbortSessionResponse*) {
  return Unary("AbortSession", ctx, store_work_, [this, req](const Caller& caller) -> Status {
    if (auto st = CheckWritable(state_.store()); !st.ok()) return st;
    if (auto st = CheckSessionScope(caller, req->session_id(), "session_id"); !st.ok()) return st;
    if (auto st = CheckOpenSession(state_.store(), req->session_id(), "session_id"); !st.ok()) return st;
    if (auto st = state_.store().AbortSession(req->session_id()); !st) return StoreFailed(st);
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::ListSessions(grpc::CallbackServerContext* ctx, const v1::ListSessionsRequest*,
                                                       v1::ListSessionsResponse* resp) {
  return Unary("ListSessions", ctx, store_work_, [this, resp]() -> Status {
    auto sessions = state_.store().ListSessions();
    if (!sessions) return StoreFailed(sessions);
    for (const auto& s : *sessions) *resp->add_sessions() = api::FromSession(s);
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::DeleteSession(grpc::CallbackServerContext* ctx,
                                                        const v1::DeleteSessionRequest* req,
                                                        v1::DeleteSessionResponse*) {
  return Unary("DeleteSession", ctx, store_work_, [this, req](const Caller& caller) -> Status {
    if (auto st = CheckWritable(state_.store()); !st.ok()) return st;
    if (auto st = CheckId(req->session_id(), "session_id"); !st.ok()) return st;
    if (auto st = CheckSessionScope(caller, req->session_id(), "session_id"); !st.ok()) return st;
    auto s = state_.store().GetSession(req->session_id());
    if (!s) return NotFoundOrStoreFailed(s, "session_id: ");
    if (auto st = state_.store().DeleteSession(req->session_id()); !st) return StoreFailed(st);
    // A committed session's submaps were in the index: drop them from it.
    if (s->state == SessionState::kCommitted)
      if (auto indexed = state_.Refresh(); !indexed)
        return indexed.retryable()
                   ? StoreFailed(indexed, "deleted, but the index rebuild could not read the store: ")
                   : Internal("deleted, but rebuilding the index failed: " + indexed.error());
    return Status::OK;
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::GetMapInfo(grpc::CallbackServerContext* ctx, const v1::GetMapInfoRequest*,
                                                     v1::GetMapInfoResponse* resp) {
  return Unary("GetMapInfo", ctx, store_work_, [this, resp]() -> Status {
    auto& store = state_.store();
    auto summary = store.Summary(/*with_blob_stats=*/false);
    if (!summary) return StoreFailed(summary);
    auto sessions = store.ListSessions();
    if (!sessions) return StoreFailed(sessions);

    for (const auto& s : *sessions) *resp->add_sessions() = api::FromSession(s);
    resp->set_submap_count(summary->submaps);
    if (summary->extent) *resp->mutable_extent() = api::FromAabb(*summary->extent);
    auto map = state_.place_map();
    if (map)
      for (const auto& k : map->descriptor_kinds()) resp->add_descriptor_kinds(k);
    resp->set_store_bytes(summary->file_bytes);
    resp->set_point_count(summary->points);
    resp->set_geometry_bytes(summary->geometry_bytes);
    resp->set_indexed_submaps(map ? map->size() : 0);
    return Status::OK;
  });
}

Result<PlatformProfile> MapServiceImpl::PlatformNamed(const std::string& name) const {
  if (name.empty()) return platform_;
  return PlatformPreset(name);
}

}  // namespace cairn::server

#include "client/cairn_client.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <tuple>

#include <thread>

#include "api/convert.h"
#include "io/text.h"
#include "grpc/health/v1/health.grpc.pb.h"

namespace cairn::client {
namespace {

bool Transient(const grpc::Status& s) {
  return s.error_code() == grpc::StatusCode::UNAVAILABLE || s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
}

// Splits submaps into request messages by count and by serialized size, so
// no message exceeds what the server accepts. A single submap larger than
// the byte budget still goes alone (the server then names it in its error).
std::vector<v1::IngestSubmapsRequest> Batches(const std::vector<v1::Submap>& submaps, size_t max_submaps,
                                              size_t max_bytes) {
  std::vector<v1::IngestSubmapsRequest> out;
  size_t bytes = 0;
  for (const v1::Submap& s : submaps) {
    const size_t size = s.ByteSizeLong();
    if (out.empty() || out.back().submaps_size() >= static_cast<int>(max_submaps) ||
        (bytes + size > max_bytes && out.back().submaps_size() > 0)) {
      out.emplace_back();
      bytes = 0;
    }
    *out.back().add_submaps() = s;
    bytes += size;
  }
  return out;
}

}  // namespace

LocalizeStream::LocalizeStream(v1::MapService::Stub& stub, std::chrono::milliseconds deadline,
                               const std::string& token) {
  context_.set_deadline(std::chrono::system_clock::now() + deadline);
  if (!token.empty()) context_.AddMetadata("authorization", "Bearer " + token);
  stream_ = stub.Localize(&context_);
}

bool LocalizeStream::Send(const v1::Scan& scan) {
  v1::LocalizeRequest req;
  *req.mutable_scan() = scan;
  return stream_->Write(req);
}

bool LocalizeStream::Read(v1::LocalizationResult* result) {
  v1::LocalizeResponse resp;
  if (!stream_->Read(&resp)) return false;
  *result = std::move(*resp.mutable_result());
  return true;
}

grpc::Status LocalizeStream::Finish() {
  if (!writes_done_) {
    stream_->WritesDone();
    writes_done_ = true;
  }
  v1::LocalizeResponse drain;
  while (stream_->Read(&drain)) {
  }
  return stream_->Finish();
}

Status LoadClientSecurity(ClientConfig* config, const std::string& tls_ca, const std::string& cert,
                          const std::string& key, const std::string& token_file, const std::string& token_env) {
  if (cert.empty() != key.empty()) return MakeError("a client certificate needs both --cert and --key");
  for (auto [path, out, what] :
       {std::tuple{tls_ca, &config->tls_ca_pem, "--tls-ca"}, std::tuple{cert, &config->tls_cert_pem, "--cert"},
        std::tuple{key, &config->tls_key_pem, "--key"}}) {
    if (path.empty()) continue;
    auto bytes = ReadFileBytes(path, 1 << 20);
    if (!bytes) return MakeError(std::string(what) + ": " + bytes.error());
    *out = std::move(bytes).value();
    config->tls = true;
  }
  std::string token;
  if (!token_file.empty()) {
    auto bytes = ReadFileBytes(token_file, 1 << 16);
    if (!bytes) return MakeError("--token-file: " + bytes.error());
    token = std::move(bytes).value();
  } else if (const char* env = token_env.empty() ? nullptr : std::getenv(token_env.c_str()); env && *env) {
    token = env;
  }
  while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) token.pop_back();
  if (!token.empty()) config->token = token;
  if (config->token.find_first_of(" \t\r\n") != std::string::npos)
    return MakeError("the token has spaces or line breaks inside; give the token alone");
  return Status::Ok();
}

ResilientLocalize::ResilientLocalize(Client& client) : client_(client) {}

grpc::Status ResilientLocalize::Localize(const v1::Scan& scan, v1::LocalizationResult* result) {
  for (int attempt = 0;; ++attempt) {
    if (!stream_) stream_ = client_.OpenLocalize();
    if (stream_->Send(scan) && stream_->Read(result)) return grpc::Status::OK;
    grpc::Status st = stream_->Finish();
    stream_.reset();
    if (st.ok()) st = grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server ended the Localize stream early");
    if (st.error_code() != grpc::StatusCode::UNAVAILABLE || attempt >= client_.config().localize_reconnects) return st;
    ++reconnects_;
    std::this_thread::sleep_for(client_.config().retry_backoff * (1 << attempt));
  }
}

grpc::Status ResilientLocalize::Finish() {
  if (!stream_) return grpc::Status::OK;
  grpc::Status st = stream_->Finish();
  stream_.reset();
  return st;
}

// "a:1,b:2" -> one gRPC target over every address, for the static
// ipv4:/ipv6: resolver, whose pick_first policy moves to the next address
// when a server goes away. Names are resolved here, once: a name that does
// not resolve (a server container already gone) is left out, so the rest
// still serve; when none resolves the first entry stays a dns: target and
// its error names it.
std::string ChannelTarget(const std::string& target) {
  if (target.find(',') == std::string::npos) return target;
  std::vector<std::string> v4, v6;
  std::string first;
  for (size_t at = 0; at <= target.size();) {
    const size_t comma = std::min(target.find(',', at), target.size());
    const std::string part = target.substr(at, comma - at);
    at = comma + 1;
    if (part.empty()) continue;
    if (first.empty()) first = part;
    std::string host, port;
    if (part.front() == '[') {
      const size_t close = part.find(']');
      if (close == std::string::npos || close + 1 >= part.size() || part[close + 1] != ':') continue;
      host = part.substr(1, close - 1);
      port = part.substr(close + 2);
    } else {
      const size_t colon = part.rfind(':');
      if (colon == std::string::npos || part.find(':') != colon) continue;  // no port, or a scheme
      host = part.substr(0, colon);
      port = part.substr(colon + 1);
    }
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    if (getaddrinfo(host.c_str(), port.c_str(), &hints, &found) != 0) continue;
    for (addrinfo* a = found; a; a = a->ai_next) {
      char ip[INET6_ADDRSTRLEN] = {0};
      if (a->ai_family == AF_INET) {
        inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(a->ai_addr)->sin_addr, ip, sizeof ip);
        const std::string addr = std::string(ip) + ":" + port;
        if (std::find(v4.begin(), v4.end(), addr) == v4.end()) v4.push_back(addr);
      } else if (a->ai_family == AF_INET6) {
        inet_ntop(AF_INET6, &reinterpret_cast<sockaddr_in6*>(a->ai_addr)->sin6_addr, ip, sizeof ip);
        const std::string addr = "[" + std::string(ip) + "]:" + port;
        if (std::find(v6.begin(), v6.end(), addr) == v6.end()) v6.push_back(addr);
      }
    }
    freeaddrinfo(found);
  }
  // One scheme per target: IPv4 when any server has one (the usual case).
  const std::vector<std::string>& addrs = v4.empty() ? v6 : v4;
  if (addrs.empty()) return first;
  std::string out = v4.empty() ? "ipv6:" : "ipv4:";
  for (size_t i = 0; i < addrs.size(); ++i) out += (i ? "," : "") + addrs[i];
  return out;
}

Client::Client(const ClientConfig& config) : config_(config) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(config_.max_message_bytes);
  args.SetMaxSendMessageSize(config_.max_message_bytes);
  if (config_.keepalive.count() > 0) {
    args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, static_cast<int>(config_.keepalive.count()));
    args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, static_cast<int>(config_.keepalive_timeout.count()));
    args.SetInt(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
    args.SetInt(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  }
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, static_cast<int>(config_.max_reconnect_backoff.count()));
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (config_.tls) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = config_.tls_ca_pem;
    ssl.pem_cert_chain = config_.tls_cert_pem;
    ssl.pem_private_key = config_.tls_key_pem;
    creds = grpc::SslCredentials(ssl);
    if (!config_.tls_server_name.empty()) args.SetSslTargetNameOverride(config_.tls_server_name);
  }
  channel_ = grpc::CreateCustomChannel(ChannelTarget(config_.target), creds, args);
  stub_ = v1::MapService::NewStub(channel_);
}

bool Client::WaitConnected(std::chrono::milliseconds timeout) {
  return channel_->WaitForConnected(std::chrono::system_clock::now() + timeout);
}

// Every call carries the deadline and, when there is one, the token. The
// header is added per call rather than as call credentials so that it also
// reaches a plaintext server on loopback (gRPC drops call credentials on
// insecure channels).
void Client::SetDeadline(grpc::ClientContext* ctx) const {
  ctx->set_deadline(std::chrono::system_clock::now() + config_.deadline);
  if (!config_.token.empty()) ctx->AddMetadata("authorization", "Bearer " + config_.token);
}

grpc::Status Client::CreateSession(const std::string& id, const std::string& name, const std::string& sensor,
                                   v1::CreateSessionResponse* out) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::CreateSessionRequest req;
  req.set_id(id);
  req.set_name(name);
  req.set_sensor(sensor);
  v1::CreateSessionResponse resp;
  auto st = stub_->CreateSession(&ctx, req, &resp);
  if (out) *out = std::move(resp);
  return st;
}

grpc::Status Client::CommitSession(const std::string& id, v1::CommitSessionResponse* out) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::CommitSessionRequest req;
  req.set_session_id(id);
  v1::CommitSessionResponse resp;
  auto st = stub_->CommitSession(&ctx, req, &resp);
  if (out) *out = std::move(resp);
  return st;
}

grpc::Status Client::AbortSession(const std::string& id) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::AbortSessionRequest req;
  req.set_session_id(id);
  v1::AbortSessionResponse resp;
  return stub_->AbortSession(&ctx, req, &resp);
}

grpc::Status Client::DeleteSession(const std::string& id) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::DeleteSessionRequest req;
  req.set_session_id(id);
  v1::DeleteSessionResponse resp;
  return stub_->DeleteSession(&ctx, req, &resp);
}

grpc::Status Client::ListSessions(std::vector<v1::Session>* out) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::ListSessionsResponse resp;
  auto st = stub_->ListSessions(&ctx, v1::ListSessionsRequest{}, &resp);
  out->assign(resp.sessions().begin(), resp.sessions().end());
  return st;
}

namespace {
// Both ingest responses carry the stored and already-present ids.
template <class Resp>
void FillReport(const Resp& resp, IngestReport* report) {
  report->stored_ids.assign(resp.stored_ids().begin(), resp.stored_ids().end());
  report->already_present_ids.assign(resp.already_present_ids().begin(), resp.already_present_ids().end());
}
}  // namespace

template <class Once>
grpc::Status Client::WithRetries(IngestReport* report, Once once) {
  IngestReport local;
  IngestReport* r = report ? report : &local;
  *r = {};
  grpc::Status st;
  for (int attempt = 0; attempt <= config_.ingest_retries; ++attempt) {
    r->attempts = attempt + 1;
    st = once(r);
    if (st.ok() || !Transient(st)) return st;
    std::this_thread::sleep_for(config_.retry_backoff * (1 << attempt));
  }
  return st;
}

// IngestSubmapsAcked in lock step: a batch, its acknowledgement (the batch
// is durable), the next. A broken stream resumes after the last
// acknowledged batch instead of re-sending everything.
grpc::Status Client::IngestFrom(const std::vector<v1::IngestSubmapsRequest>& batches, size_t* next,
                                IngestReport* report) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->IngestSubmapsAcked(&ctx);
  v1::IngestSubmapsAck ack;
  while (*next < batches.size()) {
    if (!stream->Write(batches[*next])) break;  // the server ended the call; Finish says why
    if (!stream->Read(&ack)) break;
    report->stored_ids.insert(report->stored_ids.end(), ack.stored_ids().begin(), ack.stored_ids().end());
    report->already_present_ids.insert(report->already_present_ids.end(), ack.already_present_ids().begin(),
                                       ack.already_present_ids().end());
    ++*next;
  }
  stream->WritesDone();
  while (stream->Read(&ack)) {
  }
  auto st = stream->Finish();
  if (st.ok() && *next < batches.size())
    return {grpc::StatusCode::UNAVAILABLE, "the stream ended before every batch was acknowledged"};
  return st;
}

grpc::Status Client::IngestSubmaps(const std::vector<v1::Submap>& submaps, IngestReport* report) {
  const auto batches = Batches(submaps, config_.ingest_batch_submaps, config_.ingest_batch_bytes);
  size_t next = 0;  // first batch not yet acknowledged; kept across attempts
  return WithRetries(report, [&](IngestReport* r) { return IngestFrom(batches, &next, r); });
}

std::vector<v1::IngestScansRequest> Client::ScanMessages(const std::string& session_id, uint64_t sequence,
                                                         const PosedScan& scan) const {
  const size_t per_chunk = std::max<size_t>(1, config_.scan_chunk_bytes / api::kRawBytesPerPoint);
  const size_t n = scan.cloud.size();
  const size_t chunks = std::max<size_t>(1, (n + per_chunk - 1) / per_chunk);
  std::vector<v1::IngestScansRequest> out(chunks);
  for (size_t c = 0; c < chunks; ++c) {
    v1::IngestScansRequest& m = out[c];
    m.set_session_id(session_id);
    m.set_sequence(sequence);
    m.set_chunk_index(static_cast<uint32_t>(c));
    m.set_chunk_count(static_cast<uint32_t>(chunks));
    if (c == 0) {  // the server reads pose and time from chunk 0
      m.set_time_ns(scan.time_ns);
      *m.mutable_pose() = api::FromPose(scan.pose);
      m.set_platform(config_.scans_platform);
    }
    PointCloud part;
    const size_t begin = c * per_chunk, end = std::min(n, begin + per_chunk);
    part.reserve(end - begin);
    for (size_t i = begin; i < end; ++i) part.push_back(scan.cloud.xyz[i], scan.cloud.intensity[i]);
    if (config_.scans_draco && part.size() > 0) {
      if (auto d = api::DracoCloud(part); d.ok()) {
        *m.mutable_cloud() = std::move(d).value();
        continue;
      }
      // A chunk Draco cannot encode still travels, raw.
    }
    *m.mutable_cloud() = api::RawCloud(part);
  }
  return out;
}

grpc::Status Client::IngestScansOnce(const std::string& session_id, const std::vector<PosedScan>& scans,
                                     IngestReport* report) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::IngestScansResponse resp;
  auto writer = stub_->IngestScans(&ctx, &resp);
  bool open = true;
  for (size_t i = 0; open && i < scans.size(); ++i)
    for (const auto& m : ScanMessages(session_id, i, scans[i]))
      if (!(open = writer->Write(m))) break;  // the server ended the call; Finish says why
  writer->WritesDone();
  auto st = writer->Finish();
  if (st.ok()) FillReport(resp, report);
  return st;
}

grpc::Status Client::IngestScans(const std::string& session_id, const std::vector<PosedScan>& scans,
                                 IngestReport* report) {
  return WithRetries(report, [&](IngestReport* r) { return IngestScansOnce(session_id, scans, r); });
}

grpc::Status Client::QueryPlace(const v1::Scan& scan, v1::LocalizationResult* out) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::QueryPlaceRequest req;
  *req.mutable_scan() = scan;
  v1::QueryPlaceResponse resp;
  auto st = stub_->QueryPlace(&ctx, req, &resp);
  *out = std::move(*resp.mutable_result());
  return st;
}

std::unique_ptr<LocalizeStream> Client::OpenLocalize() {
  return std::make_unique<LocalizeStream>(*stub_, config_.deadline, config_.token);
}

grpc::Status Client::GetSubmaps(const std::vector<std::string>& ids, std::vector<v1::Submap>* out,
                                v1::SubmapEncoding encoding) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::GetSubmapsRequest req;
  req.set_encoding(encoding);
  for (const auto& id : ids) req.add_ids(id);
  auto reader = stub_->GetSubmaps(&ctx, req);
  v1::GetSubmapsResponse resp;
  out->clear();
  while (reader->Read(&resp)) out->push_back(std::move(*resp.mutable_submap()));
  return reader->Finish();
}

grpc::Status Client::GetMapInfo(v1::GetMapInfoResponse* out) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  return stub_->GetMapInfo(&ctx, v1::GetMapInfoRequest{}, out);
}

grpc::Status Client::GetRegion(const v1::GetRegionRequest& request, std::vector<std::string>* drop_ids,
                               std::vector<v1::Submap>* new_submaps) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto reader = stub_->GetRegion(&ctx, request);
  v1::GetRegionResponse resp;
  drop_ids->clear();
  new_submaps->clear();
  while (reader->Read(&resp)) {
    drop_ids->insert(drop_ids->end(), resp.drop_ids().begin(), resp.drop_ids().end());
    if (resp.has_submap()) new_submaps->push_back(std::move(*resp.mutable_submap()));
  }
  return reader->Finish();
}

grpc::Status Client::HealthCheck(const std::string& service, int* status) {
  auto stub = grpc::health::v1::Health::NewStub(channel_);
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  grpc::health::v1::HealthCheckRequest req;
  req.set_service(service);
  grpc::health::v1::HealthCheckResponse resp;
  auto st = stub->Check(&ctx, req, &resp);
  *status = resp.status();
  return st;
}

grpc::Status RegionCache::UpdateCircle(double x_m, double y_m, double radius_m, Update* update) {
  v1::GetRegionRequest req;
  req.mutable_circle()->set_center_x_m(x_m);
  req.mutable_circle()->set_center_y_m(y_m);
  req.mutable_circle()->set_radius_m(radius_m);
  req.set_encoding(encoding_);
  for (const auto& [id, submap] : held_) req.add_held_ids(id);
  std::vector<std::string> drop;
  std::vector<v1::Submap> added;
  auto st = client_.GetRegion(req, &drop, &added);
  if (!st.ok()) return st;  // the cache is unchanged on failure
  Update u;
  for (const auto& id : drop)
    if (held_.erase(id)) u.dropped.push_back(id);
  for (auto& s : added) {
    u.added.push_back(s.id());
    held_[s.id()] = std::move(s);
  }
  if (update) *update = std::move(u);
  return st;
}

}  // namespace cairn::client

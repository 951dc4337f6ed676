#pragma once
// Thin C++ client of cairn.v1.MapService: sessions, batched idempotent
// ingest with retries, place queries, a localization stream, and region
// fetch with a local cache of held submaps. Depends on the generated API,
// gRPC and the codec only (no PCL, no store). Errors are grpc::Status values.
#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "cairn/v1/cairn.grpc.pb.h"
#include "common/result.h"
#include "geometry/point_cloud.h"
#include "geometry/pose.h"

namespace cairn::client {

struct ClientConfig {
  // One server, or several of one map ("10.0.0.5:50051,10.0.0.6:50051"):
  // calls go to the first that answers and move on when it goes away.
  std::string target = "127.0.0.1:50051";
  int max_message_bytes = 64 << 20;            // receive limit; a region stream sends one submap a message
  std::chrono::milliseconds deadline{60'000};  // per unary call and per whole stream
  // Ingest: submaps per request message (one all-or-nothing batch on the
  // server) and a byte budget per message that stays under the server limit.
  size_t ingest_batch_submaps = 8;
  size_t ingest_batch_bytes = 8 << 20;
  // Each batch is acknowledged once durable (IngestSubmapsAcked), so a
  // stream that failed with UNAVAILABLE or DEADLINE_EXCEEDED resumes after
  // the last acknowledged batch, this many more times.
  int ingest_retries = 2;
  // IngestScans: a scan is split into chunks of at most this many bytes of
  // points, so a full 126k-point raw scan (2 MB) fits any server limit.
  size_t scan_chunk_bytes = 1 << 20;
  bool scans_draco = false;  // Draco-encode each chunk (lossy, ~1 mm) instead of sending raw
  std::string scans_platform;  // the platform profile the server builds submaps for (empty: its default)

  // Localize (ResilientLocalize): a stream that broke with UNAVAILABLE is
  // reopened, on the next server of the list, this many times in a row.
  int localize_reconnects = 3;

  std::chrono::milliseconds retry_backoff{200};
  // Dead connections (a radio link that dropped without a FIN, a network
  // partition) are noticed by HTTP/2 pings this often, each answered within
  // keepalive_timeout; 0: no pings. 15 s stays above the server's minimum
  // ping interval (10 s). A lost connection is retried with backoff up to
  // max_reconnect_backoff (gRPC's default grows to 120 s).
  std::chrono::milliseconds keepalive{15'000};
  std::chrono::milliseconds keepalive_timeout{5'000};
  std::chrono::milliseconds max_reconnect_backoff{10'000};

  // Security. tls_ca (PEM): talk TLS and trust this CA (empty with TLS on:
  // the system's roots); tls_cert + tls_key: a client certificate (mTLS);
  // tls_server_name: the name to check in the server's certificate when
  // the target is an address. token: sent as `authorization: Bearer`.
  bool tls = false;  // set by LoadClientSecurity when any TLS file is given
  std::string tls_ca_pem, tls_cert_pem, tls_key_pem, tls_server_name;
  std::string token;
};

// Fills the TLS material and token of `config` from files: any of the paths
// may be empty; `token_file` wins over `token_env` (an environment variable
// name, e.g. CAIRN_TOKEN), which wins over a token already in config.
Status LoadClientSecurity(ClientConfig* config, const std::string& tls_ca, const std::string& cert,
                          const std::string& key, const std::string& token_file,
                          const std::string& token_env = "CAIRN_TOKEN");

struct IngestReport {
  std::vector<std::string> stored_ids;
  std::vector<std::string> already_present_ids;
  int attempts = 0;
};

// One scan of a drive for IngestScans: points in the sensor frame, the
// sensor pose in the map frame (e.g. a KITTI poses.txt line).
struct PosedScan {
  Pose pose = Pose::Identity();
  int64_t time_ns = 0;
  PointCloud cloud;
};

// One bidirectional Localize stream: Send scans, Read one result per scan.
class LocalizeStream {
 public:
  LocalizeStream(v1::MapService::Stub& stub, std::chrono::milliseconds deadline, const std::string& token = {});
  bool Send(const v1::Scan& scan);
  bool Read(v1::LocalizationResult* result);
  grpc::Status Finish();  // half-closes, drains unread results, returns the call's status
  // Ends the call from any thread (a Read waiting on it returns false):
  // for a caller that will not wait longer for an answer.
  void Cancel() { context_.TryCancel(); }

 private:
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::LocalizeRequest, v1::LocalizeResponse>> stream_;
  bool writes_done_ = false;
};

class Client;

// Localize that outlives its server: when the stream breaks with
// UNAVAILABLE (the server was killed, restarted or drained), it opens a new
// stream (with a target list, on the next server) and sends the scan again,
// up to config.localize_reconnects times in a row. Scans are independent
// queries, so a resent scan gets the same kind of answer.
class ResilientLocalize {
 public:
  explicit ResilientLocalize(Client& client);
  grpc::Status Localize(const v1::Scan& scan, v1::LocalizationResult* result);
  grpc::Status Finish();
  int reconnects() const { return reconnects_; }

 private:
  Client& client_;
  std::unique_ptr<LocalizeStream> stream_;
  int reconnects_ = 0;
};

class Client {
 public:
  explicit Client(const ClientConfig& config = {});

  const ClientConfig& config() const { return config_; }
  // Waits until the channel is connected (or the timeout passes).
  bool WaitConnected(std::chrono::milliseconds timeout);

  grpc::Status CreateSession(const std::string& id, const std::string& name, const std::string& sensor,
                             v1::CreateSessionResponse* out = nullptr);
  grpc::Status CommitSession(const std::string& id, v1::CommitSessionResponse* out = nullptr);
  grpc::Status AbortSession(const std::string& id);
  grpc::Status DeleteSession(const std::string& id);
  grpc::Status ListSessions(std::vector<v1::Session>* out);

  // Sends submaps in batches on one stream; retries the whole stream on
  // transient failures (identical re-sends are no-ops on the server).
  grpc::Status IngestSubmaps(const std::vector<v1::Submap>& submaps, IngestReport* report = nullptr);

  // Streams a whole drive (scans in travel order, from its start) to the
  // server, which builds and stores the submaps. Scans are chunked by
  // scan_chunk_bytes; the stream is re-sent whole on transient failures
  // (the server recognises submaps it already stored).
  grpc::Status IngestScans(const std::string& session_id, const std::vector<PosedScan>& scans,
                           IngestReport* report = nullptr);
  // The messages IngestScans sends for one scan (exposed for tests).
  std::vector<v1::IngestScansRequest> ScanMessages(const std::string& session_id, uint64_t sequence,
                                                   const PosedScan& scan) const;

  grpc::Status QueryPlace(const v1::Scan& scan, v1::LocalizationResult* out);
  std::unique_ptr<LocalizeStream> OpenLocalize();

  grpc::Status GetSubmaps(const std::vector<std::string>& ids, std::vector<v1::Submap>* out,
                          v1::SubmapEncoding encoding = v1::SUBMAP_ENCODING_DRACO);
  grpc::Status GetMapInfo(v1::GetMapInfoResponse* out);

  // Raw region call: the server sends the submaps not in `held_ids` and the
  // held ids to drop. RegionCache below keeps the held set for you.
  grpc::Status GetRegion(const v1::GetRegionRequest& request, std::vector<std::string>* drop_ids,
                         std::vector<v1::Submap>* new_submaps);

  // grpc.health.v1 Check; `status` gets the ServingStatus enum value.
  grpc::Status HealthCheck(const std::string& service, int* status);

  const std::shared_ptr<grpc::Channel>& channel() const { return channel_; }

 private:
  void SetDeadline(grpc::ClientContext* ctx) const;
  // Runs one whole ingest stream `once(report)` and repeats it (idempotent)
  // on transient errors, with exponential backoff.
  template <class Once>
  grpc::Status WithRetries(IngestReport* report, Once once);
  grpc::Status IngestFrom(const std::vector<v1::IngestSubmapsRequest>& batches, size_t* next, IngestReport* report);
  grpc::Status IngestScansOnce(const std::string& session_id, const std::vector<PosedScan>& scans,
                               IngestReport* report);

  ClientConfig config_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::MapService::Stub> stub_;
};

// Submaps held locally around a moving position: each Update asks only for
// what is new and drops what left the region (differential map loading).
class RegionCache {
 public:
  struct Update {
    std::vector<std::string> added, dropped;
  };
  // encoding: what each held submap carries (SUBMAP_ENCODING_LEARNED: the
  // light latent cloud only; decode it with api::DecodeLatentFeatures).
  explicit RegionCache(Client& client, v1::SubmapEncoding encoding = v1::SUBMAP_ENCODING_DRACO)
      : client_(client), encoding_(encoding) {}

  grpc::Status UpdateCircle(double x_m, double y_m, double radius_m, Update* update = nullptr);
  const std::map<std::string, v1::Submap>& submaps() const { return held_; }

 private:
  Client& client_;
  v1::SubmapEncoding encoding_;
  std::map<std::string, v1::Submap> held_;
};

}  // namespace cairn::client

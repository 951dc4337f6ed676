#pragma once
// cairn-server configuration: one struct with the defaults, filled from an
// optional YAML file (--config) and then from command-line flags, which win. Every limit here bounds memory or work per
// call.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/result.h"

namespace cairn::server {

struct ServerConfig {
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 picks a free one (printed on start)
  // The map store: a SQLite file (created if missing; "sqlite:PATH" or a
  // plain path) or a PostgreSQL database ("postgresql://user@host:port/db"),
  // which several servers can share.
  std::string store_path = "cairn.db";
  int follow_ms = 250;                 // poll the store for commits by other servers this often; 0: never
  std::string store_schema = "cairn";  // PostgreSQL schema of the map (several maps per database)
  int store_silence_ms = 10000;        // PostgreSQL: a call hearing nothing this long fails UNAVAILABLE
  int max_message_bytes = 16 << 20;    // per message, both directions
  int max_concurrent_streams = 64;     // streaming calls at once; RESOURCE_EXHAUSTED past it
  int workers = 0;                     // threads for queries (decode, descriptors, retrieval, pose); 0 = cores
  // Threads for calls that wait on the store (sessions, ingest, map info):
  // apart from the query threads, so a slow or frozen database never holds
  // up localization, which runs from memory.
  int store_workers = 2;
  // Threads that compute the descriptors of one ingest message's submaps
  // side by side; 0 = one per core.
  int ingest_threads = 0;
  // Freed memory the process keeps for reuse (common/allocator.h); 0 leaves
  // glibc's defaults, which return it and fault it back in every query.
  size_t keep_freed_mb = 512;
  size_t max_queued_jobs = 64;         // waiting heavy jobs; RESOURCE_EXHAUSTED past it
  uint32_t max_points_per_cloud = 2'000'000;
  // Finite is not enough: a point at 3e38 m or a pose at 1e300 m wrecks
  // quantization and the map's bounds (api::WireLimits).
  double max_coordinate_m = 1e5;      // |x|, |y|, |z| of a point in its cloud's frame
  double max_translation_m = 1e7;     // |x|, |y|, |z| of a pose in the map frame (UTM fits)
  int max_submaps_per_message = 64;   // one IngestSubmaps message is one store transaction
  int max_ids_per_request = 100'000;  // GetSubmaps ids, GetRegion held ids
  double max_region_radius_m = 5'000.0;
  double shutdown_grace_s = 10.0;  // in-flight calls get this long after SIGTERM/SIGINT
  std::string log_level = "info";  // spdlog level: trace debug info warn error off
  std::string port_file;           // if set, the bound port is written here once serving
  std::string learned_model;       // models/cairn-learned.safetensors: enables the learned path
  std::string vocabulary;          // models/cairn-vocab.safetensors: enables camera queries
  std::string image_model;         // models/cairn-image.safetensors: keyframes also retrieved by it
  // scan_context, retriever, fusion, or auto: fusion where the server has a
  // learned model and every submap a Retriever descriptor (it measured best,
  // README), else scan_context.
  std::string default_descriptor = "auto";
  // The platform of queries that name none (Scan.platform): car, robot, handheld.
  std::string default_platform = "car";

  // Transport security. tls_cert + tls_key: TLS (files re-read every
  // tls_reload_s, so renewed certificates apply without a restart);
  // tls_client_ca: client certificates required and verified (mTLS).
  // Without TLS the server listens only on loopback unless
  // insecure_plaintext says otherwise (a trusted network, a mesh sidecar).
  std::string tls_cert, tls_key, tls_client_ca;
  int tls_reload_s = 60;
  bool insecure_plaintext = false;
  // Callers. auth_token_key: the JWT verification key (an HS256 secret file
  // or a PEM public key), or several, comma-separated, while keys rotate;
  // with it, or with tls_client_ca, every MapService call needs a role
  // (server/auth.h). Health never does.
  std::string auth_token_key;
  std::string auth_issuer;  // required `iss` when set
  int auth_leeway_s = 30;   // clock skew allowed on token times
  bool reflection = true;   // serve gRPC reflection (the API schema) to anyone
  // A second, plaintext port serving only grpc.health.v1 (Kubernetes' gRPC
  // probes cannot speak TLS); empty: none.
  std::string health_listen;
  // Per caller (token subject, certificate CN, else peer address): calls
  // per second and burst; over it, RESOURCE_EXHAUSTED with a retry hint.
  double rate_limit_per_s = 0;  // 0: off
  double rate_limit_burst = 20;

  // Operations. metrics_listen: host:port of a plain-HTTP /metrics for
  // Prometheus (empty: none). log_format: text, or json (one object per
  // line, for log pipelines).
  std::string metrics_listen;
  std::string log_format = "text";
};

// Parses argv into `config` (starting from its current values), reading the
// YAML file named by --config first. Returns an error (naming the unknown
// key, or with the usage text on bad flags); `exit_early` is set for --help.
Status ParseFlags(int argc, char** argv, ServerConfig* config, bool* exit_early);

}  // namespace cairn::server

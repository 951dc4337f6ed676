#include "server/config.h"

#include <yaml-cpp/yaml.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <vector>

#include "common/allocator.h"
#include "map/platform.h"

namespace cairn::server {
namespace {

// The value of the last --config on the command line, or "".
std::string ConfigPath(int argc, char** argv) {
  std::string path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc)
      path = argv[++i];
    else if (a.rfind("--config=", 0) == 0)
      path = a.substr(9);
  }
  return path;
}

// Turns the YAML file into flag tokens ("--max-message-bytes", "1048576"),
// so file values go through the very same parsing and range checks as
// flags. Keys are the flag names with '_' for '-'; unknown keys are errors,
// since a misspelt limit silently left at its default is worse than a
// refusal to start.
Result<std::vector<std::string>> ConfigTokens(const std::string& path, const CLI::App& app) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    return MakeError("config " + path + ": " + e.what());
  }
  std::vector<std::string> tokens;
  if (root.IsNull()) return tokens;  // an empty file sets nothing
  if (!root.IsMap()) return MakeError("config " + path + ": the top level must be a mapping of key: value");
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    std::string flag = key;
    std::replace(flag.begin(), flag.end(), '_', '-');
    if (key == "config" || key == "help" || flag.find('-') == 0 || !app.get_option_no_throw("--" + flag))
      return MakeError("config " + path + ": unknown key '" + key + "'");
    if (!kv.second.IsScalar()) return MakeError("config " + path + ": key '" + key + "' must have a single value");
    tokens.push_back("--" + flag);
    tokens.push_back(kv.second.Scalar());
  }
  return tokens;
}

}  // namespace

Status ParseFlags(int argc, char** argv, ServerConfig* c, bool* exit_early) {
  *exit_early = false;
  CLI::App app{"cairn-server: the Cairn map service (gRPC)"};
  // File values come first in the token list, so the last value (a flag's) wins.
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  std::string config_path;
  app.add_option("--config", config_path,
                 "YAML file with the same keys as these flags ('_' for '-'); flags override it");
  app.add_option("--listen", c->listen, "address to listen on, host:port (port 0: any free port)")
      ->capture_default_str();
  app.add_option("--store", c->store_path,
                 "map store: a SQLite file (created if missing) or postgresql://user@host:port/database")
      ->capture_default_str();
  app.add_option("--store-schema", c->store_schema, "PostgreSQL schema holding the map's tables")
      ->capture_default_str();
  app.add_option("--store-silence-ms", c->store_silence_ms,
                 "PostgreSQL: abandon a store call that hears nothing from the database this long, milliseconds "
                 "(calls fail UNAVAILABLE instead of hanging on a stopped database)")
      ->capture_default_str()
      ->check(CLI::Range(100, 3'600'000));
  app.add_option("--follow-ms", c->follow_ms,
                 "check the store for sessions other servers committed this often, milliseconds (0: never)")
      ->capture_default_str()
      ->check(CLI::Range(0, 3'600'000));
  app.add_option("--max-message-bytes", c->max_message_bytes, "largest message accepted or sent")
      ->capture_default_str()
      ->check(CLI::Range(1 << 16, 1 << 30));
  app.add_option("--max-concurrent-streams", c->max_concurrent_streams, "streaming calls served at once")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  app.add_option("--workers", c->workers, "threads for queries (0: one per core)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1024));
  app.add_option("--store-workers", c->store_workers,
                 "threads for calls that wait on the store: sessions, ingest, map info")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  app.add_option("--ingest-threads", c->ingest_threads,
                 "threads computing the descriptors of one ingest message's submaps (0: one per core)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1024));
  app.add_option("--keep-freed-mb", c->keep_freed_mb,
                 "freed memory kept for reuse instead of returned to the system (0: the C library's default)")
      ->capture_default_str()
      ->check(CLI::Range(size_t{0}, cairn::kMaxKeepFreedMb));
  app.add_option("--max-queued-jobs", c->max_queued_jobs, "heavy jobs waiting for a worker")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  app.add_option("--max-points-per-cloud", c->max_points_per_cloud, "largest scan or submap accepted, points")
      ->capture_default_str()
      ->check(CLI::Range(1, 50'000'000));
  app.add_option("--max-coordinate-m", c->max_coordinate_m,
                 "largest |x|, |y|, |z| of a point in its cloud's own frame (submap or sensor frame)")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 1e9));
  app.add_option("--max-translation-m", c->max_translation_m,
                 "largest |x|, |y|, |z| of a pose's translation in the map frame")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 1e12));
  app.add_option("--max-submaps-per-message", c->max_submaps_per_message, "submaps in one IngestSubmaps message")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  app.add_option("--max-ids-per-request", c->max_ids_per_request, "ids in GetSubmaps / held ids in GetRegion")
      ->capture_default_str()
      ->check(CLI::Range(1, 10'000'000));
  app.add_option("--max-region-radius-m", c->max_region_radius_m, "largest GetRegion radius")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--shutdown-grace-s", c->shutdown_grace_s, "time in-flight calls get on SIGTERM/SIGINT")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--log-level", c->log_level, "trace, debug, info, warn, error or off")
      ->capture_default_str()
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.add_option("--port-file", c->port_file, "write the bound port to this file once serving");
  app.add_option("--tls-cert", c->tls_cert, "PEM certificate chain of this server (with --tls-key: TLS)");
  app.add_option("--tls-key", c->tls_key, "PEM private key of this server");
  app.add_option("--tls-client-ca", c->tls_client_ca, "PEM CA bundle: require and verify client certificates (mTLS)");
  app.add_option("--tls-reload-s", c->tls_reload_s, "re-read the certificate files this often, seconds")
      ->capture_default_str()
      ->check(CLI::Range(1, 86400));
  app.add_option("--insecure-plaintext", c->insecure_plaintext,
                 "allow plaintext on a non-loopback address (a trusted network only)")
      ->capture_default_str();
  app.add_option("--auth-token-key", c->auth_token_key,
                 "JWT key: a file with an HS256 secret (>= 32 bytes) or a PEM public key (RS256/ES256); every "
                 "MapService call then needs a token or a client certificate with a role");
  app.add_option("--auth-issuer", c->auth_issuer, "required token issuer (iss)");
  app.add_option("--auth-leeway-s", c->auth_leeway_s, "clock skew allowed on token exp/nbf/iat, seconds")
      ->capture_default_str()
      ->check(CLI::Range(0, 3600));
  app.add_option("--reflection", c->reflection, "serve gRPC reflection")->capture_default_str();
  app.add_option("--metrics-listen", c->metrics_listen,
                 "host:port of a plain-HTTP Prometheus /metrics endpoint (empty: none; port 0: any free one)");
  app.add_option("--log-format", c->log_format, "text, or json: one JSON object per line")
      ->capture_default_str()
      ->check(CLI::IsMember({"text", "json"}));
  app.add_option("--health-listen", c->health_listen,
                 "host:port of a plaintext port serving only grpc.health.v1 (probes that cannot speak TLS)");
  app.add_option("--rate-limit-per-s", c->rate_limit_per_s, "calls per second per caller (0: no limit)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--rate-limit-burst", c->rate_limit_burst, "calls a caller may make at once above the rate")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--learned-model", c->learned_model,
                 "weights of the learned path (models/cairn-learned.safetensors): ingest stores latent clouds and "
                 "Retriever descriptors; queries may use them")
      ->check(CLI::ExistingFile);
  app.add_option("--vocabulary", c->vocabulary,
                 "visual vocabulary of the camera path (models/cairn-vocab.safetensors): submaps with keyframes "
                 "become retrievable by images and camera queries are answered")
      ->check(CLI::ExistingFile);
  app.add_option("--image-model", c->image_model,
                 "learned image descriptor of the camera path (models/cairn-image.safetensors, with --vocabulary): "
                 "ingest describes keyframes with it and camera queries retrieve keyframes by it")
      ->check(CLI::ExistingFile);
  app.add_option("--default-descriptor", c->default_descriptor,
                 "retrieval descriptor when a query names none (auto: fusion with a learned model and a map "
                 "described by it, else scan_context)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "scan_context", "retriever", "fusion"}));
  app.add_option("--default-platform", c->default_platform,
                 "platform of queries that name none: car, robot, handheld (self-return radius, ground tilt, "
                 "speed for stream checks)")
      ->capture_default_str()
      ->check(CLI::IsMember(PlatformPresetNames()));
  std::vector<std::string> args;
  if (const std::string path = ConfigPath(argc, argv); !path.empty()) {
    auto tokens = ConfigTokens(path, app);
    if (!tokens) return MakeError(tokens.error());
    args = std::move(tokens).value();
  }
  for (int i = 1; i < argc; ++i) args.emplace_back(argv[i]);
  std::reverse(args.begin(), args.end());  // CLI11 takes the arguments last first
  try {
    app.parse(args);
  } catch (const CLI::CallForHelp& e) {
    app.exit(e);
    *exit_early = true;
    return Status::Ok();
  } catch (const CLI::ParseError& e) {
    return MakeError(std::string(e.what()) + "\n" + app.help());
  }
  return Status::Ok();
}

}  // namespace cairn::server

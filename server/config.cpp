#include "server/config.h"

#include <CLI/CLI.hpp>

namespace cairn::server {

Status ParseFlags(int argc, char** argv, ServerConfig* c, bool* exit_early) {
  *exit_early = false;
  CLI::App app{"cairn-server: the Cairn map service (gRPC)"};
  app.add_option("--listen", c->listen, "address to listen on, host:port (port 0: any free port)")->capture_default_str();
  app.add_option("--store", c->store_path, "SQLite map store file (created if missing)")->capture_default_str();
  app.add_option("--max-message-bytes", c->max_message_bytes, "largest message accepted or sent")
      ->capture_default_str()->check(CLI::Range(1 << 16, 1 << 30));
  app.add_option("--max-concurrent-streams", c->max_concurrent_streams, "streaming calls served at once")
      ->capture_default_str()->check(CLI::Range(1, 100000));
  app.add_option("--workers", c->workers, "threads for heavy work (0: one per core)")
      ->capture_default_str()->check(CLI::Range(0, 1024));
  app.add_option("--max-queued-jobs", c->max_queued_jobs, "heavy jobs waiting for a worker")
      ->capture_default_str()->check(CLI::Range(1, 1000000));
  app.add_option("--max-points-per-cloud", c->max_points_per_cloud, "largest scan or submap accepted, points")
      ->capture_default_str()->check(CLI::Range(1, 50'000'000));
  app.add_option("--max-submaps-per-message", c->max_submaps_per_message, "submaps in one IngestSubmaps message")
      ->capture_default_str()->check(CLI::Range(1, 10000));
  app.add_option("--max-ids-per-request", c->max_ids_per_request, "ids in GetSubmaps / held ids in GetRegion")
      ->capture_default_str()->check(CLI::Range(1, 10'000'000));
  app.add_option("--max-region-radius-m", c->max_region_radius_m, "largest GetRegion radius")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--shutdown-grace-s", c->shutdown_grace_s, "time in-flight calls get on SIGTERM/SIGINT")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--log-level", c->log_level, "trace, debug, info, warn, error or off")
      ->capture_default_str()->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.add_option("--port-file", c->port_file, "write the bound port to this file once serving");
  try {
    app.parse(argc, argv);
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

// cairn-server: opens the map store, serves cairn.v1.MapService with the
// standard health and reflection services, and shuts down gracefully on
// SIGTERM/SIGINT (stop accepting, give in-flight calls a grace period, drain
// the workers, close the store).
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <pthread.h>

#include "camera/image_descriptor.h"
#include "camera/vocabulary.h"
#include "common/allocator.h"
#include "learned/learned_model.h"

#include "server/config.h"
#include "server/credentials.h"
#include "server/log_format.h"
#include "server/map_state.h"
#include "server/parse_status.h"
#include "server/reflection_v1.h"
#include "server/service.h"
#include "server/work_queue.h"

namespace {

using cairn::server::ServerConfig;

// Written to a temporary name and renamed, so a reader never sees a partial file.
bool WritePortFile(const std::string& path, int port) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    if (!(f << port << "\n")) return false;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  return !ec;
}

int Serve(const ServerConfig& config, const sigset_t& signals) {
  cairn::StoreConfig store_config;
  store_config.spec = config.store_path;
  store_config.pg_schema = config.store_schema;
  store_config.pg_silence_timeout_ms = config.store_silence_ms;
  cairn::PlaceConfig place;
  if (!config.learned_model.empty()) {
    auto model = cairn::LoadLearnedModel(config.learned_model);
    if (!model) {
      spdlog::error("cannot load the learned model: {}", model.error());
      return 1;
    }
    place.learned = std::make_shared<const cairn::LearnedModel>(std::move(model).value());
    spdlog::info("learned model {}: {} codes per {} m cell, {}-d Retriever descriptor", config.learned_model,
                 place.learned->config.code_bytes, place.learned->config.voxel_m, place.learned->config.out);
  }
  if (!config.vocabulary.empty()) {
    auto vocabulary = cairn::LoadVocabulary(config.vocabulary);
    if (!vocabulary) {
      spdlog::error("cannot load the visual vocabulary: {}", vocabulary.error());
      return 1;
    }
    place.vocabulary = std::make_shared<const cairn::Vocabulary>(std::move(vocabulary).value());
    spdlog::info("visual vocabulary {}: {} words ({})", config.vocabulary, place.vocabulary->size(),
                 place.vocabulary->trained_on);
  }
  if (!config.image_model.empty()) {
    if (config.vocabulary.empty()) {
      spdlog::error("--image-model needs --vocabulary: camera queries are verified with ORB words and PnP");
      return 1;
    }
    auto model = cairn::LoadImageDescriptorModel(config.image_model);
    if (!model) {
      spdlog::error("cannot load the image descriptor: {}", model.error());
      return 1;
    }
    place.image_model = std::make_shared<const cairn::ImageDescriptorModel>(std::move(model).value());
    spdlog::info("image descriptor {}: {}-d from {}x{} thumbnails ({})", config.image_model, place.image_model->dim(),
                 place.image_model->width, place.image_model->height, place.image_model->trained_on);
  }
  auto state = cairn::server::MapState::Open(store_config, place);
  if (!state) {
    spdlog::error("cannot open the store: {}", state.error());
    return 1;
  }
  auto auth_config = cairn::server::MakeAuthConfig(config);
  if (!auth_config) {
    spdlog::error("{}", auth_config.error());
    return 1;
  }
  cairn::server::Authorizer auth(std::move(auth_config).value());
  auto credentials = cairn::server::MakeServerCredentials(config, auth);
  if (!credentials) {
    spdlog::error("{}", credentials.error());
    return 1;
  }
  cairn::server::WorkQueue work(config.workers, config.max_queued_jobs);
  cairn::server::WorkQueue store_work(config.store_workers, config.max_queued_jobs);
  cairn::server::Metrics metrics;
  cairn::server::MapServiceImpl service(config, **state, work, store_work, auth, metrics);
  cairn::server::MapState* map_state = state->get();
  metrics.SetGauges([&work, &store_work, &service, map_state, &config] {
    std::vector<cairn::server::Gauge> g;
    g.push_back({"cairn_work_queue_jobs", "Query jobs waiting for a query worker.", "", double(work.queued())});
    g.push_back({"cairn_store_queue_jobs", "Store-bound jobs (sessions, ingest) waiting for a store worker.", "",
                 double(store_work.queued())});
    g.push_back({"cairn_work_queue_capacity", "Most jobs that may wait (max_queued_jobs).", "",
                 double(config.max_queued_jobs)});
    g.push_back({"cairn_open_streams", "Streaming calls open now.", "", double(service.open_streams())});
    g.push_back({"cairn_stream_capacity", "Most streaming calls at once (max_concurrent_streams).", "",
                 double(config.max_concurrent_streams)});
    auto map = map_state->place_map();
    g.push_back(
        {"cairn_indexed_submaps", "Committed submaps in the in-memory index.", "", map ? double(map->size()) : 0.0});
    g.push_back({"cairn_map_commit_seq", "The store's commit sequence the index holds (compare across servers).", "",
                 double(map_state->cursor().commit_seq)});
    g.push_back({"cairn_store_read_only", "1 on a read replica (a PostgreSQL hot standby).", "",
                 map_state->store().read_only() ? 1.0 : 0.0});
    if (config.follow_ms > 0)  // without a follower the index is only updated by this server's commits
      g.push_back({"cairn_index_age_seconds",
                   "Seconds since the index was last found up to date with the store (grows while it is away).", "",
                   map_state->index_age_s()});
    if (map_state->store().read_only())
      g.push_back({"cairn_replica_lag_seconds", "How far this read replica's database trails the primary.", "",
                   map_state->replica_lag_s()});
    return g;
  });
  std::unique_ptr<cairn::server::MetricsEndpoint> metrics_http;
  if (!config.metrics_listen.empty()) {
    metrics_http = std::make_unique<cairn::server::MetricsEndpoint>(metrics, config.metrics_listen);
    std::string error;
    if (!metrics_http->Start(&error)) {
      spdlog::error("{}", error);
      return 1;
    }
    spdlog::info("metrics on http://{}/metrics (port {})", config.metrics_listen, metrics_http->port());
  }
  // Reflection in both versions: gRPC 1.51 brings v1alpha, newer tools ask v1.
  cairn::server::ReflectionV1 reflection_v1({"cairn.v1.MapService", "grpc.health.v1.Health",
                                             "grpc.reflection.v1.ServerReflection",
                                             "grpc.reflection.v1alpha.ServerReflection"});

  grpc::EnableDefaultHealthCheckService(true);
  if (config.reflection) grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(config.listen, *credentials, &port);
  builder.SetMaxReceiveMessageSize(config.max_message_bytes);
  builder.SetMaxSendMessageSize(config.max_message_bytes);
  // Vehicles sit behind NATs and flaky radio links: ping idle connections
  // so dead ones are noticed, and let clients ping us without calls open.
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 30'000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10'000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10'000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  builder.RegisterService(&service);
  if (config.reflection) builder.RegisterService(&reflection_v1);
  builder.experimental().SetInterceptorCreators(cairn::server::ParseStatusInterceptors());
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) {
    spdlog::error("cannot listen on {} (address in use or malformed?)", config.listen);
    return 1;
  }
  // The health-only port: the default health service and nothing else.
  std::unique_ptr<grpc::Server> health_server;
  if (!config.health_listen.empty()) {
    grpc::ServerBuilder hb;
    int health_port = 0;
    hb.AddListeningPort(config.health_listen, grpc::InsecureServerCredentials(), &health_port);
    health_server = hb.BuildAndStart();
    if (!health_server || health_port == 0) {
      spdlog::error("cannot listen on health_listen {}", config.health_listen);
      server->Shutdown();
      return 1;
    }
    spdlog::info("health only, plaintext, on {} (port {})", config.health_listen, health_port);
  }
  // Probes ask for the whole server ("") or per service; both answer, on
  // both ports.
  constexpr const char* kService = "cairn.v1.MapService";
  auto set_serving = [&](bool serving) {
    for (grpc::Server* s : {server.get(), health_server.get()}) {
      if (!s) continue;
      s->GetHealthCheckService()->SetServingStatus(serving);
      s->GetHealthCheckService()->SetServingStatus(kService, serving);
    }
  };
  set_serving(false);  // NOT_SERVING until the index is built
  spdlog::info("listening on {} (port {}, {}{}), store {}", config.listen, port,
               config.tls_cert.empty()        ? "plaintext"
               : config.tls_client_ca.empty() ? "TLS"
                                              : "mutual TLS",
               auth.enabled() ? ", callers need a role" : "", config.store_path);

  auto indexed = (*state)->Rebuild();
  if (!indexed) {
    spdlog::error("cannot build the index from {}: {}", config.store_path, indexed.error());
    server->Shutdown();
    return 1;
  }
  // Commits made through other servers on a shared store become queryable
  // here within one period.
  if (config.follow_ms > 0) (*state)->StartFollowing(std::chrono::milliseconds(config.follow_ms));
  set_serving(true);
  spdlog::info("serving: {} committed submaps indexed", *indexed);
  if (!config.port_file.empty() && !WritePortFile(config.port_file, port))
    spdlog::warn("cannot write the port file {}", config.port_file);

  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("signal {}: shutting down (grace {:.1f} s)", sig, config.shutdown_grace_s);
  set_serving(false);
  const auto grace = std::chrono::system_clock::now() +
                     std::chrono::milliseconds(static_cast<int64_t>(config.shutdown_grace_s * 1000));
  server->Shutdown(grace);  // returns once every call has finished or was cancelled at the deadline
  if (health_server) health_server->Shutdown();
  work.Shutdown();
  store_work.Shutdown();
  spdlog::info("stopped");
  return 0;  // the store closes as `state` goes out of scope
}

}  // namespace

int main(int argc, char** argv) {
  // Block the shutdown signals in every thread (threads inherit the mask);
  // the main thread takes them synchronously with sigwait.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  spdlog::set_default_logger(spdlog::stderr_color_mt("cairn-server"));
  ServerConfig config;
  bool exit_early = false;
  if (auto st = cairn::server::ParseFlags(argc, argv, &config, &exit_early); !st) {
    std::fprintf(stderr, "cairn-server: %s\n", st.error().c_str());
    return 2;
  }
  if (exit_early) return 0;
  spdlog::set_level(spdlog::level::from_str(config.log_level));
  cairn::server::SetLogFormat(config.log_format);
  if (auto why = cairn::ConfigureAllocator({config.keep_freed_mb}); !why.empty())
    spdlog::warn("keep_freed_mb: {}", why);
  return Serve(config, signals);
}

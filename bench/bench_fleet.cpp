// Commit-to-queryable on a shared store: two real cairn-server processes on
// one store holding N committed submaps; a mapper commits a few new ones
// through server A; the figures are A's commit call (it indexes the new
// submaps before answering) and the time until server B, which only
// follows the store, reports them indexed. Beside them, what every commit
// cost before the index grew in place: a full index build (B's start-up,
// which loads all N). Printed per map size, in one run.
//   bench_fleet [--store postgresql://...] [--sizes 1000,10000] [--new 5]
// Without --store each size gets a fresh SQLite file.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "client/cairn_client.h"
#include "store/map_store.h"
#include "support/server_process.h"
#include "support/synthetic.h"
#include "synthetic_map.h"

namespace cairn {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

uint64_t Indexed(client::Client& c) {
  v1::GetMapInfoResponse info;
  return c.GetMapInfo(&info).ok() ? info.indexed_submaps() : 0;
}

int Run(const std::string& store_url, const std::vector<int>& sizes, int fresh) {
  auto made = bench::MakeTemplates(4000, 16, 500);
  if (!made) {
    std::fprintf(stderr, "bench_fleet: %s\n", made.error().c_str());
    return 1;
  }
  const std::vector<bench::SubmapTemplate> templates = std::move(made).value();
  std::printf(
      "| map submaps | full index build (B start-up) | commit of %d new, on A | queryable on B after commit "
      "| B's index update |\n|---|---|---|---|---|\n",
      fresh);
  const auto dir = std::filesystem::temp_directory_path() / ("cairn-bench-fleet-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  for (int n : sizes) {
    StoreConfig sc;
    if (store_url.empty()) {
      sc.spec = (dir / ("map-" + std::to_string(n) + ".db")).string();
    } else {
      sc.spec = store_url;
      sc.pg_schema = "bench_fleet_" + std::to_string(getpid()) + "_" + std::to_string(n);
    }
    {
      auto store = OpenStore(sc);
      if (!store) {
        std::fprintf(stderr, "bench_fleet: %s\n", store.error().c_str());
        return 1;
      }
      std::fprintf(stderr, "map of %d submaps:\n", n);
      if (auto st = bench::FillGrid(**store, templates, "base", n); !st) {
        std::fprintf(stderr, "bench_fleet: %s\n", st.error().c_str());
        return 1;
      }
    }
    std::vector<std::string> flags = {"--follow-ms", "100", "--log-level", "info"};
    if (!store_url.empty()) flags.insert(flags.end(), {"--store-schema", sc.pg_schema});
    const std::string spec = store_url.empty() ? sc.spec : store_url;
    testing::ServerProcess a(flags, spec);
    const auto b0 = Clock::now();
    testing::ServerProcess b(flags, spec);  // reports its port once the index is built
    const double build_ms = Ms(b0, Clock::now());
    if (!a.started() || !b.started()) {
      std::fprintf(stderr, "bench_fleet: a server did not start: %s %s\n", a.error().c_str(), b.error().c_str());
      return 1;
    }
    client::ClientConfig ca, cb;
    ca.target = a.target();
    cb.target = b.target();
    client::Client ma(ca), mb(cb);
    ma.WaitConnected(std::chrono::seconds(10));
    mb.WaitConnected(std::chrono::seconds(10));
    std::vector<v1::Submap> more;
    for (int i = 0; i < fresh; ++i)
      more.push_back(testing::WireSubmap("new/" + std::to_string(i), "new", templates[i % 16].cloud,
                                         testing::At(-100.0 - 40 * i, 0, 0)));
    if (!ma.CreateSession("new", "new", "sim").ok() || !ma.IngestSubmaps(more).ok()) {
      std::fprintf(stderr, "bench_fleet: ingest through A failed\n");
      return 1;
    }
    const auto c0 = Clock::now();
    if (auto st = ma.CommitSession("new"); !st.ok()) {
      std::fprintf(stderr, "bench_fleet: commit: %s\n", st.error_message().c_str());
      return 1;
    }
    const double commit_ms = Ms(c0, Clock::now());
    const uint64_t want = uint64_t(n + fresh);
    while (Indexed(mb) < want && Clock::now() - c0 < std::chrono::seconds(60))
      std::this_thread::sleep_for(std::chrono::milliseconds(25));  // GetMapInfo itself reads the store
    const double follow_ms = Ms(c0, Clock::now());
    if (Indexed(mb) < want) {
      std::fprintf(stderr, "bench_fleet: server B never indexed the commit\n");
      return 1;
    }
    // B's own account of the update: "index updated from the store: 5 submaps in X ms".
    double b_update_ms = -1;
    const std::string log = b.Log();
    if (const size_t at = log.rfind("index updated from the store:"); at != std::string::npos)
      if (const size_t in = log.find(" in ", at); in != std::string::npos)
        b_update_ms = std::atof(log.c_str() + in + 4);
    std::printf("| %d | %.0f ms | %.1f ms | %.0f ms | %.1f ms |\n", n, build_ms, commit_ms, follow_ms, b_update_ms);
    std::fflush(stdout);
  }
  std::filesystem::remove_all(dir);
  std::printf(
      "\nB polls the store every 100 ms (--follow-ms) and is probed with GetMapInfo every 25 ms, so "
      "'queryable on B' includes up to one period and the probe; 'B's index update' is B's own time to "
      "read and index the new submaps.\n");
  return 0;
}

}  // namespace
}  // namespace cairn

int main(int argc, char** argv) {
  CLI::App app{"bench_fleet: commit-to-queryable on a store shared by two servers, against a full index build"};
  std::string store;
  std::vector<int> sizes = {1000, 10000};
  int fresh = 5;
  app.add_option("--store", store, "postgresql://... (default: a fresh SQLite file per size)");
  app.add_option("--sizes", sizes, "map sizes, submaps")->delimiter(',');
  app.add_option("--new", fresh, "submaps in the committed session")->check(CLI::Range(1, 1000));
  CLI11_PARSE(app, argc, argv);
  return cairn::Run(store, sizes, fresh);
}

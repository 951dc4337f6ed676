// The map store per backend, at the MapStore interface the server uses:
//  - ingest rate: submaps/s and MB/s for one session, and for 8 sessions
//    ingested at once (one connection each, as 8 mapping rigs through
//    servers on one database), batches of 8 like the client's;
//  - region queries on a map of --submaps committed submaps: the footprint
//    query alone (ListSubmaps intersecting a box), and the whole region
//    (the query plus every submap's record), p50 and p99;
//  - with --standby URL (a PostgreSQL hot standby of --store): replica lag,
//    from a commit on the primary to the change cursor moving on the standby;
//  - with --outages (PostgreSQL under scripts/with-postgres.sh, which
//    exports CAIRN_POSTGRES_KILL/START/FREEZE/THAW): time until calls work
//    again after a crash and restart, and how long a call takes to fail on a
//    stopped database and to work again after it continues.
// Rows are markdown, one per backend; run once per backend in one session:
//   bench_store --store sqlite
//   bench_store --store "$CAIRN_POSTGRES_URL" --standby "$CAIRN_POSTGRES_STANDBY_URL" --outages
#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <thread>

#include <unistd.h>

#include "bench_util.h"
#include "store/map_store.h"
#include "support/synthetic.h"
#include "synthetic_map.h"

namespace cairn {
namespace {

using Clock = std::chrono::steady_clock;
using bench::Ms;

size_t RecordBytes(const SubmapRecord& r) {
  size_t n = r.geometry.size();
  for (const auto& [k, v] : r.descriptors) n += v.size();
  for (const auto& [k, v] : r.local_features) n += v.size();
  return n;
}

// One session of `n` submaps in batches of 8, committed.
Status IngestSession(MapStore& store, const std::vector<bench::SubmapTemplate>& templates, const std::string& session,
                     int n, double y_m, size_t* bytes) {
  if (auto s = store.CreateSession({session, session, "bench"}); !s) return MakeError(s.error());
  std::vector<SubmapRecord> batch;
  for (int i = 0; i < n; ++i) {
    batch.push_back(bench::TemplateRecord(templates[i % templates.size()], session, i, testing::At(2.0 * i, y_m, 0)));
    *bytes += RecordBytes(batch.back());
    if (batch.size() == 8 || i == n - 1) {
      if (auto p = store.PutSubmaps(batch); !p) return MakeError(p.error());
      batch.clear();
    }
  }
  return store.CommitSession(session);
}

struct Rate {
  double submaps_per_s = 0, mb_per_s = 0;
};

Rate IngestRate(const StoreConfig& sc, const std::vector<bench::SubmapTemplate>& templates, const std::string& prefix,
                int sessions, int total) {
  std::vector<std::unique_ptr<MapStore>> stores;
  for (int s = 0; s < sessions; ++s) {
    auto st = OpenStore(sc);
    if (!st) {
      std::fprintf(stderr, "bench_store: %s\n", st.error().c_str());
      std::exit(1);
    }
    stores.push_back(std::move(st).value());
  }
  std::vector<size_t> bytes(sessions, 0);
  std::atomic<bool> ok{true};
  const auto t0 = Clock::now();
  std::vector<std::thread> threads;
  for (int s = 0; s < sessions; ++s)
    threads.emplace_back([&, s] {
      auto st = IngestSession(*stores[s], templates, prefix + std::to_string(s), total / sessions, 500.0 + 50.0 * s,
                              &bytes[s]);
      if (!st) {
        std::fprintf(stderr, "bench_store: ingest: %s\n", st.error().c_str());
        ok = false;
      }
    });
  for (auto& t : threads) t.join();
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!ok) std::exit(1);
  size_t all = 0;
  for (size_t b : bytes) all += b;
  return {(total / sessions) * sessions / s, all / 1e6 / s};
}

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

bool RunScript(const char* env) {
  const char* script = std::getenv(env);
  if (!script) return false;
  return std::system((std::string(script) + " > /dev/null 2>&1").c_str()) == 0;
}

// Seconds until `store` answers again, polling every 10 ms (up to 60 s).
double UntilAnswering(MapStore& store) {
  const auto t0 = Clock::now();
  while (Clock::now() - t0 < std::chrono::seconds(60)) {
    if (store.ListSessions()) return std::chrono::duration<double>(Clock::now() - t0).count();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return -1;
}

int Run(const std::string& spec, const std::string& standby, bool outages, int submaps, int ingest, int queries,
        double radius_m) {
  const bool pg = IsPostgresSpec(spec);
  StoreConfig sc;
  sc.spec = spec;
  std::filesystem::path tmp;
  if (pg) {
    sc.pg_schema = "bench_store_" + std::to_string(getpid());
  } else {
    tmp = std::filesystem::temp_directory_path() / ("cairn-bench-store-" + std::to_string(getpid()));
    std::filesystem::create_directories(tmp);
    sc.spec = (tmp / "map.db").string();
  }
  const char* backend = pg ? "PostgreSQL" : "SQLite";
  std::fprintf(stderr, "bench_store: %s; templates (60k-point and 4k-point submaps)...\n", backend);
  auto made_big = bench::MakeTemplates(60000, 8, 600);
  auto made_small = bench::MakeTemplates(4000, 16, 600);
  if (!made_big || !made_small) {
    std::fprintf(stderr, "bench_store: %s\n", (made_big ? made_small : made_big).error().c_str());
    return 1;
  }
  const auto big = std::move(made_big).value();
  const auto small = std::move(made_small).value();

  std::fprintf(stderr, "  ingest: 1 session of %d submaps\n", ingest);
  const Rate one = IngestRate(sc, big, "one", 1, ingest);
  std::fprintf(stderr, "  ingest: 8 sessions at once, %d submaps in all\n", ingest);
  const Rate eight = IngestRate(sc, big, "eight", 8, ingest);

  auto store = OpenStore(sc);
  if (!store) {
    std::fprintf(stderr, "bench_store: %s\n", store.error().c_str());
    return 1;
  }
  if (auto st = bench::FillGrid(**store, small, "grid", submaps); !st) {
    std::fprintf(stderr, "bench_store: %s\n", st.error().c_str());
    return 1;
  }
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> x(0, 40.0 * 100), y(0, 40.0 * (submaps / 100));
  std::vector<double> list_ms, fetch_ms;
  size_t hits = 0;
  for (int q = 0; q < queries; ++q) {
    const double cx = x(rng), cy = y(rng);
    SubmapFilter f;
    f.session_id = "grid";
    f.intersects =
        Aabb{Eigen::Vector3f(cx - radius_m, cy - radius_m, -1e4), Eigen::Vector3f(cx + radius_m, cy + radius_m, 1e4)};
    const auto t0 = Clock::now();
    auto listed = (*store)->ListSubmaps(f);
    const auto t1 = Clock::now();
    if (!listed) {
      std::fprintf(stderr, "bench_store: %s\n", listed.error().c_str());
      return 1;
    }
    for (const Submap& m : *listed)
      if (!(*store)->GetSubmap(m.id)) return 1;
    const auto t2 = Clock::now();
    list_ms.push_back(Ms(t1 - t0));
    fetch_ms.push_back(Ms(t2 - t0));
    hits += listed->size();
  }

  std::string lag = "n/a", crash = "n/a", freeze = "n/a";
  if (!standby.empty()) {
    StoreConfig ssc = sc;
    ssc.spec = standby;
    auto replica = OpenStore(ssc);
    if (!replica) {
      std::fprintf(stderr, "bench_store: standby: %s\n", replica.error().c_str());
      return 1;
    }
    std::vector<double> lags;
    for (int k = 0; k < 20; ++k) {
      const std::string id = "lag" + std::to_string(k);
      if (!(*store)->CreateSession({id, id, "bench"}) ||
          !(*store)->PutSubmaps({bench::TemplateRecord(small[0], id, 0, testing::At(0, -100.0 - k, 0))}))
        return 1;
      const auto t0 = Clock::now();
      if (!(*store)->CommitSession(id)) return 1;
      const uint64_t want = (*store)->Changes().value().commit_seq;
      auto seen = [&] {
        auto c = (*replica)->Changes();
        return c && c->commit_seq >= want;
      };
      while (!seen() && Clock::now() - t0 < std::chrono::seconds(10))
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      lags.push_back(Ms(Clock::now() - t0));
    }
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.1f / %.1f ms", Percentile(lags, 0.5),
                  *std::max_element(lags.begin(), lags.end()));
    lag = buf;
  }
  if (outages && pg) {
    if (!RunScript("CAIRN_POSTGRES_KILL") || !RunScript("CAIRN_POSTGRES_START")) {
      std::fprintf(stderr, "bench_store: --outages needs scripts/with-postgres.sh (CAIRN_POSTGRES_KILL/START)\n");
      return 1;
    }
    char buf[128];
    std::snprintf(buf, sizeof buf, "%.2f s", UntilAnswering(**store));
    crash = buf;
    if (!RunScript("CAIRN_POSTGRES_FREEZE")) {
      std::fprintf(stderr, "bench_store: --outages needs CAIRN_POSTGRES_FREEZE/THAW\n");
      return 1;
    }
    const auto t0 = Clock::now();
    const bool failed = !(*store)->ListSessions();
    const double fail_s = std::chrono::duration<double>(Clock::now() - t0).count();
    RunScript("CAIRN_POSTGRES_THAW");
    const double back_s = UntilAnswering(**store);
    std::snprintf(buf, sizeof buf, "%s after %.2f s (silence limit %.0f s), answers %.2f s after SIGCONT",
                  failed ? "fails" : "did NOT fail", fail_s, StoreConfig{}.pg_silence_timeout_ms / 1000.0, back_s);
    freeze = buf;
  }
  store->reset();
  if (!pg) std::filesystem::remove_all(tmp);
  std::printf(
      "| backend | ingest, 1 session | ingest, 8 sessions at once | footprint query p50 / p99 | whole region "
      "p50 / p99 | submaps per region | replica lag p50 / max | calls work again after a crash + restart | "
      "stopped database (SIGSTOP) |\n|---|---|---|---|---|---|---|---|---|\n");
  std::printf(
      "| %s | %.0f submaps/s (%.1f MB/s) | %.0f submaps/s (%.1f MB/s) | %.2f / %.2f ms | %.1f / %.1f ms | %.1f "
      "| %s | %s | %s |\n",
      backend, one.submaps_per_s, one.mb_per_s, eight.submaps_per_s, eight.mb_per_s, Percentile(list_ms, 0.5),
      Percentile(list_ms, 0.99), Percentile(fetch_ms, 0.5), Percentile(fetch_ms, 0.99),
      static_cast<double>(hits) / queries, lag.c_str(), crash.c_str(), freeze.c_str());
  std::printf(
      "\n%d-submap map (a 100 x %d grid, 40 m apart, 4k-point submaps); %d random squares of half-width %.0f m; "
      "ingest with 60k-point submaps (%.0f kB each with descriptors), batches of 8.\n",
      submaps, submaps / 100, queries, radius_m,
      RecordBytes(bench::TemplateRecord(big[0], "x", 0, Pose::Identity())) / 1e3);
  return 0;
}

}  // namespace
}  // namespace cairn

int main(int argc, char** argv) {
  CLI::App app{"bench_store: ingest rate, region queries, replica lag and outage recovery per store backend"};
  std::string store, standby;
  bool outages = false;
  int submaps = 10000, ingest = 400, queries = 1000;
  double radius = 100;
  app.add_option("--store", store, "'sqlite' (a fresh file in the temp folder) or a postgresql:// URL (a fresh schema)")
      ->required();
  app.add_option("--standby", standby, "postgresql:// URL of a hot standby of --store: measure replica lag");
  app.add_flag("--outages", outages, "PostgreSQL under scripts/with-postgres.sh: crash/restart and SIGSTOP recovery");
  app.add_option("--submaps", submaps, "submaps in the map for region queries")->capture_default_str();
  app.add_option("--ingest", ingest, "submaps ingested per rate measurement")->capture_default_str();
  app.add_option("--queries", queries, "region queries")->capture_default_str();
  app.add_option("--radius", radius, "half-width of a query square, metres")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  return cairn::Run(store, standby, outages, submaps, ingest, queries, radius);
}

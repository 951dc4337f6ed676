// cairn-load: a fleet against one running server. N vehicles stream
// Localize at a fixed rate each (a scan waits for its answer, as a vehicle's
// localizer would; a late answer delays the next scan, it does not pile
// up), M mappers ingest sessions of submaps and commit them. Every few
// seconds a progress line; at the end the achieved rates, p50/p99/p999 per
// RPC, the status codes seen and, with --server-pid, the server's resident
// memory over time (maximum against its value after one minute).
// Bounded in time (--duration-s) and stops by itself; loopback only by
// default (it refuses other targets unless --any-target).
// For fault tests (scripts/fault-test.sh): --events writes every finished
// call (wall-clock ms, RPC, status), --acked every submap id the server
// acknowledged as durable, and a vehicle waits at most --answer-timeout-s
// for an answer before it cancels the stream (DEADLINE_EXCEEDED) and opens
// another, as a vehicle's localizer would rather than wait forever.
//   cairn-load --server 127.0.0.1:50051 --vehicles 64 --rate-hz 1 --mappers 4 --duration-s 600 --server-pid PID
#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "bench_util.h"
#include "api/convert.h"
#include "client/cairn_client.h"
#include "support/synthetic.h"

namespace cairn {
namespace {

using Clock = std::chrono::steady_clock;

struct Stats {
  std::mutex mu;
  std::map<std::string, std::vector<double>> ms;  // per RPC
  std::map<std::string, std::map<std::string, uint64_t>> codes;
  FILE* events = nullptr;  // --events: unix_ms,rpc,code,latency_ms
  FILE* acked = nullptr;   // --acked: submap ids acknowledged durable
  void Add(const std::string& rpc, const grpc::Status& st, double latency_ms) {
    std::lock_guard lock(mu);
    if (st.ok()) ms[rpc].push_back(latency_ms);
    ++codes[rpc][st.ok() ? "OK" : std::string(api::StatusCodeName(st.error_code())) + " " + st.error_message().substr(0, 60)];
    if (events) {
      const auto now = std::chrono::duration_cast<std::chrono::milliseconds>(
                           std::chrono::system_clock::now().time_since_epoch())
                           .count();
      std::fprintf(events, "%lld,%s,%s,%.1f\n", static_cast<long long>(now), rpc.c_str(), api::StatusCodeName(st.error_code()),
                   latency_ms);
    }
  }
  void Acked(const client::IngestReport& r) {
    if (!acked) return;
    std::lock_guard lock(mu);
    for (const auto* ids : {&r.stored_ids, &r.already_present_ids})
      for (const auto& id : *ids) std::fprintf(acked, "%s\n", id.c_str());
    std::fflush(acked);  // acknowledged is acknowledged, even if this process dies next
  }
};

// Vehicles waiting for an answer, so a watchdog can cancel the ones that
// waited too long.
struct Waiting {
  std::mutex mu;
  std::map<int, std::pair<client::LocalizeStream*, Clock::time_point>> since;
};

using bench::Pct;

long RssKb(int pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

struct Options {
  std::string target = "127.0.0.1:50051";
  int vehicles = 16, mappers = 2, server_pid = 0, submaps_per_session = 40;
  double rate_hz = 1.0, duration_s = 60, answer_timeout_s = 0, call_timeout_s = 60;
  std::string events, acked;
};

int Run(const Options& o) {
  const std::string& target = o.target;
  const int vehicles = o.vehicles, mappers = o.mappers, server_pid = o.server_pid;
  const double rate_hz = o.rate_hz, duration_s = o.duration_s;
  const auto t0 = Clock::now();
  const auto until = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(duration_s));
  Stats stats;
  if (!o.events.empty() && !(stats.events = std::fopen(o.events.c_str(), "w"))) {
    std::fprintf(stderr, "cairn-load: cannot write %s\n", o.events.c_str());
    return 2;
  }
  if (!o.acked.empty() && !(stats.acked = std::fopen(o.acked.c_str(), "w"))) {
    std::fprintf(stderr, "cairn-load: cannot write %s\n", o.acked.c_str());
    return 2;
  }
  Waiting waiting;
  std::atomic<uint64_t> scans{0}, submaps{0};
  // Scans of the map's places: the mappers' first session holds them.
  std::vector<v1::Scan> queries;
  for (int i = 0; i < 8; ++i) {
    v1::Scan q;
    *q.mutable_cloud() = api::RawCloud(testing::Street(4000, 900 + i));
    queries.push_back(q);
  }
  {
    client::ClientConfig cc;
    cc.target = target;
    client::Client seed(cc);
    if (!seed.WaitConnected(std::chrono::seconds(10))) {
      std::fprintf(stderr, "cairn-load: cannot reach %s\n", target.c_str());
      return 3;
    }
    const std::string id = "load-base-" + std::to_string(getpid());
    std::vector<v1::Submap> base;
    for (int i = 0; i < 8; ++i)
      base.push_back(testing::WireSubmap(id + "/" + std::to_string(i), id, testing::Street(4000, 900 + i),
                                         testing::At(50.0 * i, 0, 0)));
    client::IngestReport report;
    if (!seed.CreateSession(id, id, "load").ok() || !seed.IngestSubmaps(base, &report).ok() ||
        !seed.CommitSession(id).ok()) {
      std::fprintf(stderr, "cairn-load: cannot seed the map\n");
      return 1;
    }
    stats.Acked(report);
  }
  std::vector<std::thread> threads;
  for (int v = 0; v < vehicles; ++v)
    threads.emplace_back([&, v] {
      client::ClientConfig cc;
      cc.target = target;
      cc.deadline = std::chrono::milliseconds(static_cast<int64_t>(duration_s * 1000) + 60'000);
      client::Client c(cc);
      auto stream = c.OpenLocalize();
      const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / rate_hz));
      auto next = Clock::now() + period * v / std::max(1, vehicles);  // spread the starts
      auto reopen = [&] {
        std::lock_guard lock(waiting.mu);
        waiting.since.erase(v);
        stream = c.OpenLocalize();
      };
      for (uint64_t k = 0; Clock::now() < until; ++k) {
        std::this_thread::sleep_until(next);
        next += period;
        if (Clock::now() > next) next = Clock::now();  // late: no catch-up burst
        v1::Scan scan = queries[(v + k) % queries.size()];
        scan.set_sequence(k);
        const auto s0 = Clock::now();
        {
          std::lock_guard lock(waiting.mu);
          waiting.since[v] = {stream.get(), s0};
        }
        v1::LocalizationResult r;
        const bool answered = stream->Send(scan) && stream->Read(&r);
        bool timed_out = false;
        {
          std::lock_guard lock(waiting.mu);
          timed_out = waiting.since[v].first == nullptr;  // the watchdog cancelled it
          waiting.since.erase(v);
        }
        if (!answered) {
          const grpc::Status st = stream->Finish();
          stats.Add("Localize",
                    timed_out ? grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "no answer in --answer-timeout-s")
                              : st,
                    0);
          reopen();
          continue;
        }
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - s0).count();
        stats.Add(
            "Localize",
            r.error_code() == 0 ? grpc::Status::OK : grpc::Status(grpc::StatusCode(r.error_code()), r.error_message()),
            ms);
        ++scans;
      }
      stream->Finish();
    });
  for (int m = 0; m < mappers; ++m)
    threads.emplace_back([&, m] {
      client::ClientConfig cc;
      cc.target = target;
      cc.ingest_batch_submaps = 4;
      cc.deadline = std::chrono::milliseconds(static_cast<int64_t>(o.call_timeout_s * 1000));
      client::Client c(cc);
      for (int session = 0; Clock::now() < until; ++session) {
        const std::string id =
            "load-" + std::to_string(getpid()) + "-m" + std::to_string(m) + "-" + std::to_string(session);
        const auto c0 = Clock::now();
        auto st = c.CreateSession(id, id, "load");
        stats.Add("CreateSession", st, std::chrono::duration<double, std::milli>(Clock::now() - c0).count());
        for (int i = 0; i < o.submaps_per_session && Clock::now() < until && st.ok(); i += 4) {
          std::vector<v1::Submap> batch;
          for (int j = i; j < i + 4; ++j)
            batch.push_back(testing::WireSubmap(id + "/" + std::to_string(j), id, testing::Street(4000, 2000 + j),
                                                testing::At(1000.0 + 50.0 * j, 200.0 * m + 10.0 * session, 0)));
          const auto s0 = Clock::now();
          client::IngestReport report;
          st = c.IngestSubmaps(batch, &report);
          stats.Acked(report);
          stats.Add("IngestSubmaps(4)", st, std::chrono::duration<double, std::milli>(Clock::now() - s0).count());
          if (st.ok()) submaps += 4;
        }
        if (!st.ok()) {  // a fault: no hot loop of failing calls
          std::this_thread::sleep_for(std::chrono::milliseconds(500));
          continue;
        }
        const auto s0 = Clock::now();
        st = c.CommitSession(id);
        stats.Add("CommitSession", st, std::chrono::duration<double, std::milli>(Clock::now() - s0).count());
      }
    });

  long rss_1min = -1, rss_max = -1, rss_first = server_pid > 0 ? RssKb(server_pid) : -1;
  for (auto next = t0 + std::chrono::seconds(10); Clock::now() < until;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(o.answer_timeout_s > 0 ? 250 : 1000));
    if (o.answer_timeout_s > 0) {
      const auto limit = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.answer_timeout_s));
      std::lock_guard lock(waiting.mu);
      for (auto& [v, w] : waiting.since)
        if (w.first && Clock::now() - w.second > limit) {
          w.first->Cancel();  // the vehicle's Read returns; it counts the status and reopens
          w.first = nullptr;
        }
    }
    const double t = std::chrono::duration<double>(Clock::now() - t0).count();
    if (server_pid > 0) {
      const long rss = RssKb(server_pid);
      rss_max = std::max(rss_max, rss);
      if (rss_1min < 0 && t >= 60) rss_1min = rss;
    }
    if (Clock::now() >= next) {
      next += std::chrono::seconds(10);
      std::fprintf(stderr, "cairn-load: %5.0f s  %.1f scans/s  %llu submaps ingested%s\n", t, scans / t,
                   static_cast<unsigned long long>(submaps.load()),
                   server_pid > 0 ? (", server RSS " + std::to_string(RssKb(server_pid) / 1024) + " MiB").c_str() : "");
    }
  }
  for (auto& th : threads) th.join();
  const double total_s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("cairn-load: %d vehicles at %.2f Hz, %d mappers, %.0f s against %s\n", vehicles, rate_hz, mappers,
              total_s, target.c_str());
  std::printf("Localize: %.1f scans/s achieved (%.1f asked); ingest: %.1f submaps/s\n", scans / total_s,
              vehicles * rate_hz, submaps / total_s);
  std::printf("| RPC | calls OK | p50 ms | p99 ms | p999 ms |\n|---|---|---|---|---|\n");
  for (const auto& [rpc, v] : stats.ms)
    std::printf("| %s | %zu | %.1f | %.1f | %.1f |\n", rpc.c_str(), v.size(), Pct(v, 0.5), Pct(v, 0.99), Pct(v, 0.999));
  uint64_t errors = 0;
  std::printf("status codes:\n");
  for (const auto& [rpc, codes] : stats.codes)
    for (const auto& [code, n] : codes) {
      std::printf("  %-18s %-70s %llu\n", rpc.c_str(), code.c_str(), static_cast<unsigned long long>(n));
      if (code != "OK") errors += n;
    }
  if (server_pid > 0)
    std::printf("server RSS: %.0f MiB at start, %s after 1 min, %.0f MiB max\n", rss_first / 1024.0,
                rss_1min < 0 ? "n/a" : (std::to_string(rss_1min / 1024) + " MiB").c_str(), rss_max / 1024.0);
  std::printf("errors: %llu\n", static_cast<unsigned long long>(errors));
  if (stats.events) std::fclose(stats.events);
  if (stats.acked) std::fclose(stats.acked);
  return errors == 0 ? 0 : 1;
}

}  // namespace
}  // namespace cairn

int main(int argc, char** argv) {
  CLI::App app{"cairn-load: Localize streams and ingesting mappers against a running cairn-server"};
  cairn::Options o;
  bool any_target = false;
  app.add_option("--server", o.target, "cairn-server address")->capture_default_str();
  app.add_option("--vehicles", o.vehicles, "Localize streams")->capture_default_str()->check(CLI::Range(0, 1024));
  app.add_option("--rate-hz", o.rate_hz, "scans per second per vehicle")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--mappers", o.mappers, "ingesting mappers")->capture_default_str()->check(CLI::Range(0, 64));
  app.add_option("--submaps-per-session", o.submaps_per_session, "submaps a mapper ingests before committing")
      ->capture_default_str()
      ->check(CLI::Range(4, 100000));
  app.add_option("--duration-s", o.duration_s, "how long")->capture_default_str()->check(CLI::Range(1.0, 7200.0));
  app.add_option("--server-pid", o.server_pid, "sample this process's RSS every second");
  app.add_option("--answer-timeout-s", o.answer_timeout_s,
                 "a vehicle cancels its stream after waiting this long for an answer (0: waits)")
      ->capture_default_str();
  app.add_option("--call-timeout-s", o.call_timeout_s, "deadline of a mapper's calls")->capture_default_str();
  app.add_option("--events", o.events, "write every finished call here (unix_ms,rpc,status,ms)");
  app.add_option("--acked", o.acked, "write every submap id acknowledged durable here");
  app.add_flag("--any-target", any_target, "allow a non-loopback target (only where you may send load)");
  CLI11_PARSE(app, argc, argv);
  const std::string& target = o.target;
  if (!any_target && target.rfind("127.", 0) != 0 && target.rfind("localhost:", 0) != 0 &&
      target.rfind("[::1]", 0) != 0) {
    std::fprintf(stderr, "cairn-load: %s is not a loopback address; pass --any-target if load may go there\n",
                 target.c_str());
    return 2;
  }
  return cairn::Run(o);
}

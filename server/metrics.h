#pragma once
// What the server counts, in Prometheus' text exposition format (0.0.4):
// calls by method and status, latency histograms per method and per query
// stage, ingest volume, store errors; gauges (queue depth, open streams,
// index size, replica state) are read when scraped. One Metrics object per
// server, shared by the handlers; no global registry.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace cairn::server {

// Latency buckets, seconds: 1 ms to 30 s.
inline constexpr std::array<double, 14> kLatencyBuckets = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                                           0.25,  0.5,    1.0,   2.5,  5.0,   10.0, 30.0};

class Histogram {
 public:
  void Observe(double seconds);
  // Appends `name_bucket{labels,le=...}`, `_sum` and `_count` lines.
  void Render(const std::string& name, const std::string& labels, std::string* out) const;

 private:
  mutable std::mutex mu_;
  std::array<uint64_t, kLatencyBuckets.size()> counts_{};
  uint64_t count_ = 0;
  double sum_ = 0;
};

struct Gauge {
  std::string name, help, labels;  // labels: `kind="x"` or empty
  double value = 0;
};

class Metrics {
 public:
  void CallFinished(const std::string& method, const char* code, double seconds);
  // One query stage: descriptor, retrieval, verification, pose.
  void Stage(const std::string& stage, double seconds);
  void Ingested(uint64_t submaps, uint64_t bytes);
  void StoreError() { store_errors_.fetch_add(1); }
  void RateLimited() { rate_limited_.fetch_add(1); }
  // Gauges read at each scrape (the service's queue, streams, index).
  void SetGauges(std::function<std::vector<Gauge>()> gauges);

  std::string Render() const;

 private:
  mutable std::mutex mu_;
  std::map<std::pair<std::string, std::string>, uint64_t> calls_;  // (method, code)
  std::map<std::string, Histogram> call_seconds_;                  // per method
  std::map<std::string, Histogram> stage_seconds_;                 // per stage
  std::function<std::vector<Gauge>()> gauges_;
  std::atomic<uint64_t> ingest_submaps_{0}, ingest_bytes_{0}, store_errors_{0}, rate_limited_{0};
};

// GET /metrics (and /healthz) over plain HTTP on its own port, for
// Prometheus. cpp-httplib stays in metrics_http.cpp.
class MetricsEndpoint {
 public:
  MetricsEndpoint(const Metrics& metrics, std::string listen);  // "host:port", port 0: any free one
  ~MetricsEndpoint();
  bool Start(std::string* error);  // binds and serves on its own thread
  int port() const { return port_; }
  void Stop();

 private:
  struct Impl;
  const Metrics& metrics_;
  std::string listen_;
  int port_ = 0;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cairn::server

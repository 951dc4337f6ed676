#include "server/metrics.h"

#include <cstdio>

namespace cairn::server {
namespace {

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

void Header(std::string* out, const std::string& name, const char* type, const std::string& help) {
  *out += "# HELP " + name + " " + help + "\n# TYPE " + name + " " + type + "\n";
}

}  // namespace

void Histogram::Observe(double seconds) {
  std::lock_guard lock(mu_);
  for (size_t i = 0; i < kLatencyBuckets.size(); ++i)
    if (seconds <= kLatencyBuckets[i]) ++counts_[i];
  ++count_;
  sum_ += seconds;
}

void Histogram::Render(const std::string& name, const std::string& labels, std::string* out) const {
  std::lock_guard lock(mu_);
  const std::string sep = labels.empty() ? "" : labels + ",";
  for (size_t i = 0; i < kLatencyBuckets.size(); ++i)
    *out += name + "_bucket{" + sep + "le=\"" + Num(kLatencyBuckets[i]) + "\"} " + std::to_string(counts_[i]) + "\n";
  *out += name + "_bucket{" + sep + "le=\"+Inf\"} " + std::to_string(count_) + "\n";
  const std::string braces = labels.empty() ? "" : "{" + labels + "}";
  *out += name + "_sum" + braces + " " + Num(sum_) + "\n";
  *out += name + "_count" + braces + " " + std::to_string(count_) + "\n";
}

void Metrics::CallFinished(const std::string& method, const char* code, double seconds) {
  Histogram* h = nullptr;
  {
    std::lock_guard lock(mu_);
    ++calls_[{method, code}];
    h = &call_seconds_[method];  // std::map nodes do not move
  }
  h->Observe(seconds);
}

void Metrics::Stage(const std::string& stage, double seconds) {
  Histogram* h = nullptr;
  {
    std::lock_guard lock(mu_);
    h = &stage_seconds_[stage];
  }
  h->Observe(seconds);
}

void Metrics::Ingested(uint64_t submaps, uint64_t bytes) {
  ingest_submaps_.fetch_add(submaps);
  ingest_bytes_.fetch_add(bytes);
}

void Metrics::SetGauges(std::function<std::vector<Gauge>()> gauges) {
  std::lock_guard lock(mu_);
  gauges_ = std::move(gauges);
}

std::string Metrics::Render() const {
  std::string out;
  std::function<std::vector<Gauge>()> gauges;
  {
    std::lock_guard lock(mu_);
    Header(&out, "cairn_calls_total", "counter", "Finished calls by method and gRPC status.");
    for (const auto& [key, n] : calls_)
      out += "cairn_calls_total{method=\"" + key.first + "\",code=\"" + key.second + "\"} " + std::to_string(n) + "\n";
    Header(&out, "cairn_call_seconds", "histogram", "Call duration by method, seconds (streams: the whole stream).");
    for (const auto& [method, h] : call_seconds_) h.Render("cairn_call_seconds", "method=\"" + method + "\"", &out);
    Header(&out, "cairn_query_stage_seconds", "histogram",
           "Place query stages (descriptor, retrieval, verification, pose), seconds per query.");
    for (const auto& [stage, h] : stage_seconds_)
      h.Render("cairn_query_stage_seconds", "stage=\"" + stage + "\"", &out);
    gauges = gauges_;
  }
  Header(&out, "cairn_ingest_submaps_total", "counter", "Submaps stored by ingest calls.");
  out += "cairn_ingest_submaps_total " + std::to_string(ingest_submaps_.load()) + "\n";
  Header(&out, "cairn_ingest_bytes_total", "counter",
         "Bytes stored by ingest calls (geometry, descriptors, local features).");
  out += "cairn_ingest_bytes_total " + std::to_string(ingest_bytes_.load()) + "\n";
  Header(&out, "cairn_store_errors_total", "counter", "Store calls that failed (database away, disk errors).");
  out += "cairn_store_errors_total " + std::to_string(store_errors_.load()) + "\n";
  Header(&out, "cairn_rate_limited_total", "counter", "Calls refused by the per-caller rate limit.");
  out += "cairn_rate_limited_total " + std::to_string(rate_limited_.load()) + "\n";
  if (gauges) {
    std::string last;
    for (const Gauge& g : gauges()) {
      if (g.name != last) Header(&out, g.name, "gauge", g.help);
      last = g.name;
      out += g.name + (g.labels.empty() ? "" : "{" + g.labels + "}") + " " + Num(g.value) + "\n";
    }
  }
  return out;
}

}  // namespace cairn::server

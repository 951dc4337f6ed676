#pragma once
// Benchmark report: plain structs written as (and read back from) the JSON
// list that the plotting/summary scripts consume. JSON keys are fixed here:
//   [{"benchmark", "descriptor", "rerank", "database_size", "queries",
//     "results": {"<threshold>": {"<condition>": {<ConditionMetrics keys>}}},
//     "latency_ms": {"p50", "p95", "p99"},
//     "stage_latency_ms": {"<stage>": {"p50", "p95", "p99"}},
//     "index_memory_bytes", "bytes_per_submap"}, ...]
// Thresholds are named like "25m" and "4m"; conditions like "clean",
// "yaw30", "yaw180", "down50", "down80", "outliers256". Fractions are in
// [0, 1]. A NaN (an undefined metric, e.g. pose error with no accepted
// query) is written as null and read back as NaN.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/result.h"

namespace cairn::eval {

struct ConditionMetrics {
  double recall_at_1 = 0.0;
  double recall_at_5 = 0.0;
  double recall_at_10 = 0.0;
  double recall_at_1pct = 0.0;
  double max_f1 = 0.0;
  double extended_precision = 0.0;
  double awc_ft = 0.0;
  double pose_error_m_median = 0.0;
  double pose_error_deg_median = 0.0;
  double pose_error_m_p95 = 0.0;
  double pose_error_deg_p95 = 0.0;
  double trigger_ratio = 0.0;  // fraction of queries for which the rerank trigger fired
  bool operator==(const ConditionMetrics&) const = default;
};

struct LatencyPercentiles {
  double p50 = 0.0, p95 = 0.0, p99 = 0.0;
  bool operator==(const LatencyPercentiles&) const = default;
};

struct VariantReport {
  std::string benchmark;   // e.g. "sim-boreas"
  std::string descriptor;  // e.g. "scan_context"
  std::string rerank;      // e.g. "trigger"
  std::int64_t database_size = 0;
  std::int64_t queries = 0;
  // threshold name -> condition name -> metrics
  std::map<std::string, std::map<std::string, ConditionMetrics>> results;
  LatencyPercentiles latency_ms;
  std::map<std::string, LatencyPercentiles> stage_latency_ms;  // stage name -> percentiles
  std::int64_t index_memory_bytes = 0;
  double bytes_per_submap = 0.0;
  bool operator==(const VariantReport&) const = default;
};

// Pretty-printed JSON text of the list.
std::string ReportToJson(const std::vector<VariantReport>& reports);
Result<std::vector<VariantReport>> ReportFromJson(const std::string& text);

Status WriteReport(const std::vector<VariantReport>& reports, const std::string& path);
Result<std::vector<VariantReport>> ReadReport(const std::string& path);

}  // namespace cairn::eval

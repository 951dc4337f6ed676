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
#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/result.h"
#include "eval/metrics.h"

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
  // Pose prior honesty. A prior is wrong when off by more than 1 m or 5 degrees.
  double reliable_ratio = 0.0;        // queries whose prior is flagged reliable (coverage)
  double reliable_wrong_ratio = 0.0;  // of the reliable priors, the wrong ones (NaN with none reliable)
  double nees_within_bound = 0.0;     // of the reliable right priors, NEES within the chi2(6) 95% bound 12.59
  // Pose success as visual localization benchmarks report it: queries whose
  // prior (reliable or not) lies within (0.25 m, 2 deg), (0.5 m, 5 deg), (5 m, 10 deg).
  double pose_success_fine = 0.0, pose_success_medium = 0.0, pose_success_coarse = 0.0;
  double reliable_error_m_median = 0.0, reliable_error_deg_median = 0.0;  // over the reliable priors
  double reliable_wrong_5m_ratio = 0.0;  // of the reliable priors, those off by more than 5 m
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

// Curve data for the figures, written beside the report as
// <benchmark>-curves.json; tools/plot_eval.py draws PR curves, Recall@N and
// route maps from it. Columns are parallel lists; keys are fixed here:
//   {"format": "cairn-eval-curves", "version": 1, "benchmark",
//    "database": {"x": [...], "y": [...]},   (map submap origins, m)
//    "curves": [{"variant", "descriptor", "rerank", "match_threshold", "condition",
//                "pr": {"threshold": [...], "precision": [...], "recall": [...]},
//                "recall_at_n": {"n": [1, 2, ...], "recall": [...], "num_evaluated"},
//                "queries": {"x": [...], "y": [...],
//                            "outcome": ["correct" | "wrong" | "rejected", ...]}}, ...]}
// "match_threshold" is a report threshold name ("25m"); pr.threshold is the
// similarity threshold of each PR point, strictest first. NaN is null.
enum class RouteOutcome { kCorrect, kWrong, kRejected };  // rejected: no reliable pose prior

struct RoutePoint {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // the query's true position
  RouteOutcome outcome = RouteOutcome::kRejected;
};

// One variant under one match threshold and condition.
struct CurveSet {
  std::string variant;  // cairn-eval's name, e.g. "trigger" or "retriever/none"
  std::string descriptor, rerank, match_threshold, condition;
  std::vector<PrPoint> pr_curve;
  RecallCurve recall_at_n;
  std::vector<RoutePoint> queries;
};

struct EvalCurves {
  std::string benchmark;
  std::vector<Eigen::Vector2d> database;
  std::vector<CurveSet> curves;
};

const char* RouteOutcomeName(RouteOutcome outcome);  // "correct", "wrong", "rejected"
std::string CurvesToJson(const EvalCurves& curves);
Status WriteCurves(const EvalCurves& curves, const std::string& path);

}  // namespace cairn::eval

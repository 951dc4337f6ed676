#include "eval/report.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <system_error>

namespace cairn::eval {
namespace {

// ordered_json keeps the documented key order in the file, for people who
// read it; readers do not depend on order.
using ojson = nlohmann::ordered_json;
using json = nlohmann::json;

// The metric keys, in file order, with their struct members.
struct MetricField {
  const char* key;
  double ConditionMetrics::*member;
};
constexpr MetricField kMetricFields[] = {
    {"recall_at_1", &ConditionMetrics::recall_at_1},
    {"recall_at_5", &ConditionMetrics::recall_at_5},
    {"recall_at_10", &ConditionMetrics::recall_at_10},
    {"recall_at_1pct", &ConditionMetrics::recall_at_1pct},
    {"max_f1", &ConditionMetrics::max_f1},
    {"extended_precision", &ConditionMetrics::extended_precision},
    {"awc_ft", &ConditionMetrics::awc_ft},
    {"pose_error_m_median", &ConditionMetrics::pose_error_m_median},
    {"pose_error_deg_median", &ConditionMetrics::pose_error_deg_median},
    {"pose_error_m_p95", &ConditionMetrics::pose_error_m_p95},
    {"pose_error_deg_p95", &ConditionMetrics::pose_error_deg_p95},
    {"trigger_ratio", &ConditionMetrics::trigger_ratio},
    {"reliable_ratio", &ConditionMetrics::reliable_ratio},
    {"reliable_wrong_ratio", &ConditionMetrics::reliable_wrong_ratio},
    {"nees_within_bound", &ConditionMetrics::nees_within_bound},
    {"pose_success_fine", &ConditionMetrics::pose_success_fine},
    {"pose_success_medium", &ConditionMetrics::pose_success_medium},
    {"pose_success_coarse", &ConditionMetrics::pose_success_coarse},
    {"reliable_error_m_median", &ConditionMetrics::reliable_error_m_median},
    {"reliable_error_deg_median", &ConditionMetrics::reliable_error_deg_median},
    {"reliable_wrong_5m_ratio", &ConditionMetrics::reliable_wrong_5m_ratio},
};

// nlohmann writes non-finite numbers as null already; being explicit keeps
// the reader's null -> NaN rule visibly symmetric.
ojson Number(double v) { return std::isfinite(v) ? ojson(v) : ojson(nullptr); }

ojson ToJson(const LatencyPercentiles& l) {
  ojson j = ojson::object();
  j["p50"] = Number(l.p50);
  j["p95"] = Number(l.p95);
  j["p99"] = Number(l.p99);
  return j;
}

ojson ToJson(const VariantReport& r) {
  ojson j = ojson::object();
  j["benchmark"] = r.benchmark;
  j["descriptor"] = r.descriptor;
  j["rerank"] = r.rerank;
  j["database_size"] = r.database_size;
  j["queries"] = r.queries;
  ojson results = ojson::object();
  for (const auto& [threshold, conditions] : r.results) {
    ojson per_condition = ojson::object();
    for (const auto& [condition, m] : conditions) {
      ojson metrics = ojson::object();
      for (const auto& f : kMetricFields) metrics[f.key] = Number(m.*f.member);
      per_condition[condition] = std::move(metrics);
    }
    results[threshold] = std::move(per_condition);
  }
  j["results"] = std::move(results);
  j["latency_ms"] = ToJson(r.latency_ms);
  ojson stages = ojson::object();
  for (const auto& [stage, l] : r.stage_latency_ms) stages[stage] = ToJson(l);
  j["stage_latency_ms"] = std::move(stages);
  j["index_memory_bytes"] = r.index_memory_bytes;
  j["bytes_per_submap"] = Number(r.bytes_per_submap);
  return j;
}

// Readers name the JSON path of what was wrong, so a bad file is easy to fix.
Result<const json*> Member(const json& obj, const char* key, const std::string& where) {
  if (!obj.is_object()) return MakeError("report: " + where + " is not an object");
  const auto it = obj.find(key);
  if (it == obj.end()) return MakeError("report: " + where + " lacks key \"" + key + "\"");
  return &*it;
}

Result<double> ReadNumber(const json& obj, const char* key, const std::string& where) {
  auto m = Member(obj, key, where);
  if (!m) return Error{m.error()};
  if ((*m)->is_null()) return std::numeric_limits<double>::quiet_NaN();
  if (!(*m)->is_number()) return MakeError("report: " + where + "." + key + " is not a number");
  return (*m)->get<double>();
}

Result<std::int64_t> ReadInteger(const json& obj, const char* key, const std::string& where) {
  auto m = Member(obj, key, where);
  if (!m) return Error{m.error()};
  if (!(*m)->is_number_integer()) return MakeError("report: " + where + "." + key + " is not an integer");
  return (*m)->get<std::int64_t>();
}

Result<std::string> ReadString(const json& obj, const char* key, const std::string& where) {
  auto m = Member(obj, key, where);
  if (!m) return Error{m.error()};
  if (!(*m)->is_string()) return MakeError("report: " + where + "." + key + " is not a string");
  return (*m)->get<std::string>();
}

Result<LatencyPercentiles> ReadLatency(const json& obj, const std::string& where) {
  LatencyPercentiles l;
  auto p50 = ReadNumber(obj, "p50", where);
  if (!p50) return Error{p50.error()};
  auto p95 = ReadNumber(obj, "p95", where);
  if (!p95) return Error{p95.error()};
  auto p99 = ReadNumber(obj, "p99", where);
  if (!p99) return Error{p99.error()};
  l.p50 = *p50;
  l.p95 = *p95;
  l.p99 = *p99;
  return l;
}

Result<VariantReport> ReadVariant(const json& j, const std::string& where) {
  VariantReport r;
  auto benchmark = ReadString(j, "benchmark", where);
  if (!benchmark) return Error{benchmark.error()};
  auto descriptor = ReadString(j, "descriptor", where);
  if (!descriptor) return Error{descriptor.error()};
  auto rerank = ReadString(j, "rerank", where);
  if (!rerank) return Error{rerank.error()};
  auto database_size = ReadInteger(j, "database_size", where);
  if (!database_size) return Error{database_size.error()};
  auto queries = ReadInteger(j, "queries", where);
  if (!queries) return Error{queries.error()};
  auto index_memory = ReadInteger(j, "index_memory_bytes", where);
  if (!index_memory) return Error{index_memory.error()};
  auto bytes_per_submap = ReadNumber(j, "bytes_per_submap", where);
  if (!bytes_per_submap) return Error{bytes_per_submap.error()};
  r.benchmark = *benchmark;
  r.descriptor = *descriptor;
  r.rerank = *rerank;
  r.database_size = *database_size;
  r.queries = *queries;
  r.index_memory_bytes = *index_memory;
  r.bytes_per_submap = *bytes_per_submap;

  auto results = Member(j, "results", where);
  if (!results) return Error{results.error()};
  if (!(*results)->is_object()) return MakeError("report: " + where + ".results is not an object");
  for (const auto& [threshold, conditions] : (*results)->items()) {
    const std::string twhere = where + ".results." + threshold;
    if (!conditions.is_object()) return MakeError("report: " + twhere + " is not an object");
    auto& out = r.results[threshold];
    for (const auto& [condition, metrics] : conditions.items()) {
      const std::string cwhere = twhere + "." + condition;
      ConditionMetrics m;
      for (const auto& f : kMetricFields) {
        auto v = ReadNumber(metrics, f.key, cwhere);
        if (!v) return Error{v.error()};
        m.*f.member = *v;
      }
      out[condition] = m;
    }
  }

  auto latency = Member(j, "latency_ms", where);
  if (!latency) return Error{latency.error()};
  auto l = ReadLatency(**latency, where + ".latency_ms");
  if (!l) return Error{l.error()};
  r.latency_ms = *l;

  auto stages = Member(j, "stage_latency_ms", where);
  if (!stages) return Error{stages.error()};
  if (!(*stages)->is_object()) return MakeError("report: " + where + ".stage_latency_ms is not an object");
  for (const auto& [stage, value] : (*stages)->items()) {
    auto s = ReadLatency(value, where + ".stage_latency_ms." + stage);
    if (!s) return Error{s.error()};
    r.stage_latency_ms[stage] = *s;
  }
  return r;
}

// Write beside the target and rename, so a reader never sees half a file.
Status WriteTextAtomically(const std::string& text, const std::string& path) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return MakeError("cannot open " + tmp + " for writing (does its folder exist and is it writable?)");
    out << text;
    out.flush();
    if (!out) return MakeError("error writing " + tmp + " (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return MakeError("cannot rename " + tmp + " to " + path + ": " + ec.message());
  return Status::Ok();
}

// Curves are parallel columns: compact, and one list per axis for plotting.
ojson PrColumns(const std::vector<PrPoint>& curve) {
  ojson threshold = ojson::array(), precision = ojson::array(), recall = ojson::array();
  for (const auto& p : curve) {
    threshold.push_back(Number(p.threshold));
    precision.push_back(Number(p.precision));
    recall.push_back(Number(p.recall));
  }
  ojson j = ojson::object();
  j["threshold"] = std::move(threshold);
  j["precision"] = std::move(precision);
  j["recall"] = std::move(recall);
  return j;
}

ojson RecallColumns(const RecallCurve& curve) {
  ojson n = ojson::array(), recall = ojson::array();
  for (std::size_t i = 0; i < curve.recall.size(); ++i) {
    n.push_back(i + 1);
    recall.push_back(Number(curve.recall[i]));
  }
  ojson j = ojson::object();
  j["n"] = std::move(n);
  j["recall"] = std::move(recall);
  j["num_evaluated"] = curve.num_evaluated;
  return j;
}

ojson XyColumns(const std::vector<Eigen::Vector2d>& points) {
  ojson x = ojson::array(), y = ojson::array();
  for (const auto& p : points) {
    x.push_back(Number(p.x()));
    y.push_back(Number(p.y()));
  }
  ojson j = ojson::object();
  j["x"] = std::move(x);
  j["y"] = std::move(y);
  return j;
}

ojson QueryColumns(const std::vector<RoutePoint>& queries) {
  std::vector<Eigen::Vector2d> xy;
  ojson outcome = ojson::array();
  for (const auto& q : queries) {
    xy.push_back(q.xy);
    outcome.push_back(RouteOutcomeName(q.outcome));
  }
  ojson j = XyColumns(xy);
  j["outcome"] = std::move(outcome);
  return j;
}

ojson ToJson(const CurveSet& c) {
  ojson j = ojson::object();
  j["variant"] = c.variant;
  j["descriptor"] = c.descriptor;
  j["rerank"] = c.rerank;
  j["match_threshold"] = c.match_threshold;
  j["condition"] = c.condition;
  j["pr"] = PrColumns(c.pr_curve);
  j["recall_at_n"] = RecallColumns(c.recall_at_n);
  j["queries"] = QueryColumns(c.queries);
  return j;
}

}  // namespace

const char* RouteOutcomeName(RouteOutcome outcome) {
  switch (outcome) {
    case RouteOutcome::kCorrect: return "correct";
    case RouteOutcome::kWrong: return "wrong";
    case RouteOutcome::kRejected: return "rejected";
  }
  return "rejected";
}

std::string CurvesToJson(const EvalCurves& curves) {
  ojson j = ojson::object();
  j["format"] = "cairn-eval-curves";  // lets tools/plot_eval.py reject other JSON files
  j["version"] = 1;
  j["benchmark"] = curves.benchmark;
  j["database"] = XyColumns(curves.database);
  ojson list = ojson::array();
  for (const auto& c : curves.curves) list.push_back(ToJson(c));
  j["curves"] = std::move(list);
  return j.dump(1) + "\n";
}

Status WriteCurves(const EvalCurves& curves, const std::string& path) {
  return WriteTextAtomically(CurvesToJson(curves), path);
}

std::string ReportToJson(const std::vector<VariantReport>& reports) {
  ojson list = ojson::array();
  for (const auto& r : reports) list.push_back(ToJson(r));
  return list.dump(2) + "\n";
}

Result<std::vector<VariantReport>> ReportFromJson(const std::string& text) {
  json root = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return MakeError("report: not valid JSON");
  if (!root.is_array()) return MakeError("report: top level is not a list");
  std::vector<VariantReport> out;
  out.reserve(root.size());
  for (std::size_t i = 0; i < root.size(); ++i) {
    auto r = ReadVariant(root[i], "[" + std::to_string(i) + "]");
    if (!r) return Error{r.error()};
    out.push_back(std::move(*r));
  }
  return out;
}

Status WriteReport(const std::vector<VariantReport>& reports, const std::string& path) {
  return WriteTextAtomically(ReportToJson(reports), path);
}

Result<std::vector<VariantReport>> ReadReport(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError("cannot open report " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  auto r = ReportFromJson(ss.str());
  if (!r) return MakeError(path + ": " + r.error());
  return r;
}

}  // namespace cairn::eval

#include "eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "geometry/pose.h"

namespace cairn::eval {
namespace {

// A hand-built outcome may mark a correct rank without has_true_match; a
// correct retrieval proves a true match exists.
bool HasMatch(const QueryOutcome& o) { return o.has_true_match || o.first_correct_rank >= 0; }

double F1(double p, double r) { return p + r > 0.0 ? 2.0 * p * r / (p + r) : 0.0; }

// Outcomes sorted by similarity with suffix counts, so the confusion counts at
// any threshold cost one binary search.
class ThresholdCounter {
 public:
  explicit ThresholdCounter(const std::vector<QueryOutcome>& outcomes) {
    std::vector<const QueryOutcome*> sorted;
    sorted.reserve(outcomes.size());
    for (const auto& o : outcomes) sorted.push_back(&o);
    // A NaN similarity ranks lowest (never accepted), which also keeps the
    // sort's ordering strict.
    auto key = [](const QueryOutcome* o) {
      return std::isnan(o->similarity) ? -std::numeric_limits<double>::infinity() : o->similarity;
    };
    std::sort(sorted.begin(), sorted.end(),
              [&](const QueryOutcome* a, const QueryOutcome* b) { return key(a) < key(b); });
    const std::size_t n = sorted.size();
    sims_.resize(n);
    tp_.assign(n + 1, 0);
    fp_.assign(n + 1, 0);
    match_.assign(n + 1, 0);
    for (std::size_t i = n; i-- > 0;) {
      const QueryOutcome& o = *sorted[i];
      sims_[i] = key(&o);
      tp_[i] = tp_[i + 1] + (o.top1_correct() ? 1 : 0);
      fp_[i] = fp_[i + 1] + (o.top1_correct() ? 0 : 1);
      match_[i] = match_[i + 1] + (HasMatch(o) ? 1 : 0);
    }
  }

  PrPoint At(double threshold) const {
    // First index with similarity >= threshold: everything from there on is accepted.
    const std::size_t k = std::lower_bound(sims_.begin(), sims_.end(), threshold) - sims_.begin();
    PrPoint p;
    p.threshold = threshold;
    p.tp = tp_[k];
    p.fp = fp_[k];
    p.fn = match_[0] - match_[k];  // rejected with a true match
    p.tn = k - p.fn;               // rejected without one
    if (p.tp > 0) {
      p.precision = static_cast<double>(p.tp) / static_cast<double>(p.tp + p.fp);
      p.recall = static_cast<double>(p.tp) / static_cast<double>(p.tp + p.fn);
      p.f1 = F1(p.precision, p.recall);
    }
    return p;
  }

  const std::vector<double>& similarities() const { return sims_; }

 private:
  std::vector<double> sims_;                  // ascending
  std::vector<std::size_t> tp_, fp_, match_;  // counts over [i, n)
};

}  // namespace

Result<std::vector<QueryOutcome>> ClassifyQueries(const std::vector<Query>& queries,
                                                  const std::vector<Eigen::Vector3d>& database,
                                                  const MatchConfig& config) {
  if (!(config.distance_threshold_m > 0.0))
    return MakeError("ClassifyQueries: distance_threshold_m must be > 0, got " +
                     std::to_string(config.distance_threshold_m));
  const double thr2 = config.distance_threshold_m * config.distance_threshold_m;
  auto within = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    const Eigen::Vector3d d = a - b;
    return (config.planar ? d.head<2>().squaredNorm() : d.squaredNorm()) <= thr2;
  };

  std::vector<QueryOutcome> out;
  out.reserve(queries.size());
  for (std::size_t qi = 0; qi < queries.size(); ++qi) {
    const Query& q = queries[qi];
    if (!q.ranked.empty() && !std::isfinite(q.similarity))
      return MakeError("ClassifyQueries: query " + std::to_string(qi) + " has a non-finite similarity");
    QueryOutcome o;
    // Nothing retrieved means nothing to accept: NaN is rejected at every threshold.
    o.similarity = q.ranked.empty() ? std::numeric_limits<double>::quiet_NaN() : q.similarity;
    // Brute force: evaluation sets are thousands by thousands, and exactness
    // of the ground truth matters more than speed here.
    for (const auto& p : database) {
      if (within(q.position, p)) {
        o.has_true_match = true;
        break;
      }
    }
    for (std::size_t r = 0; r < q.ranked.size(); ++r) {
      const int idx = q.ranked[r];
      if (idx < 0 || static_cast<std::size_t>(idx) >= database.size())
        return MakeError("ClassifyQueries: query " + std::to_string(qi) + " ranks database index " +
                         std::to_string(idx) + " outside [0, " + std::to_string(database.size()) + ")");
      if (o.first_correct_rank < 0 && within(q.position, database[idx])) o.first_correct_rank = static_cast<int>(r);
    }
    out.push_back(o);
  }
  return out;
}

RecallCurve RecallAtN(const std::vector<QueryOutcome>& outcomes, int max_n) {
  RecallCurve curve;
  if (max_n < 1) return curve;
  // hits[r] = number of queries whose first true match is at rank r.
  std::vector<std::size_t> hits(max_n, 0);
  for (const auto& o : outcomes) {
    if (!HasMatch(o)) continue;
    ++curve.num_evaluated;
    if (o.first_correct_rank >= 0 && o.first_correct_rank < max_n) ++hits[o.first_correct_rank];
  }
  curve.recall.assign(max_n, 0.0);
  if (curve.num_evaluated == 0) return curve;
  std::size_t cumulative = 0;
  for (int n = 0; n < max_n; ++n) {
    cumulative += hits[n];
    curve.recall[n] = static_cast<double>(cumulative) / static_cast<double>(curve.num_evaluated);
  }
  return curve;
}

int OnePercentN(std::size_t database_size) {
  // Half to even, as Python 3's round() in the PointNetVLAD-lineage scripts.
  return std::max(static_cast<int>(std::nearbyint(static_cast<double>(database_size) / 100.0)), 1);
}

double RecallAtOnePercent(const std::vector<QueryOutcome>& outcomes, std::size_t database_size) {
  const int n = OnePercentN(database_size);
  return RecallAtN(outcomes, n).recall.back();
}

PrPoint PrAtThreshold(const std::vector<QueryOutcome>& outcomes, double threshold) {
  return ThresholdCounter(outcomes).At(threshold);
}

std::vector<PrPoint> PrecisionRecallCurve(const std::vector<QueryOutcome>& outcomes) {
  const ThresholdCounter counter(outcomes);
  const auto& sims = counter.similarities();
  std::vector<PrPoint> curve;
  for (std::size_t i = sims.size(); i-- > 0;) {
    if (i + 1 < sims.size() && sims[i] == sims[i + 1]) continue;  // one point per distinct value
    if (std::isinf(sims[i]) && sims[i] < 0.0) break;              // NaN similarities: never accepted
    curve.push_back(counter.At(sims[i]));
  }
  return curve;
}

double MaxF1(const std::vector<PrPoint>& curve) {
  double best = 0.0;
  for (const auto& p : curve) best = std::max(best, p.f1);
  return best;
}

double ExtendedPrecision(const std::vector<PrPoint>& curve) {
  if (curve.empty()) return 0.0;
  const PrPoint& strictest = curve.front();
  const bool perfect_start = strictest.tp > 0 && strictest.fp == 0;
  const double p_r0 = strictest.precision;
  double r_p100 = 0.0;
  if (perfect_start) {
    // Counted, not compared as floats: precision is exactly 1 iff FP = 0.
    for (const auto& p : curve)
      if (p.tp > 0 && p.fp == 0) r_p100 = std::max(r_p100, p.recall);
  }
  return (p_r0 + r_p100) / 2.0;
}

std::vector<double> F1AtThresholds(const std::vector<QueryOutcome>& outcomes, const std::vector<double>& thresholds) {
  const ThresholdCounter counter(outcomes);
  std::vector<double> f1;
  f1.reserve(thresholds.size());
  for (double t : thresholds) f1.push_back(counter.At(t).f1);
  return f1;
}

Result<double> NormalizedAwcFt(const std::vector<std::vector<QueryOutcome>>& sessions, int num_thresholds) {
  if (sessions.empty()) return MakeError("NormalizedAwcFt: no query sessions");
  if (num_thresholds < 2)
    return MakeError("NormalizedAwcFt: num_thresholds must be >= 2, got " + std::to_string(num_thresholds));
  double a = std::numeric_limits<double>::infinity();
  double b = -std::numeric_limits<double>::infinity();
  for (std::size_t s = 0; s < sessions.size(); ++s) {
    if (sessions[s].empty()) return MakeError("NormalizedAwcFt: session " + std::to_string(s) + " has no queries");
    for (const auto& o : sessions[s]) {
      if (std::isnan(o.similarity)) continue;
      a = std::min(a, o.similarity);
      b = std::max(b, o.similarity);
    }
  }
  if (sessions.size() == 1) return 0.0;
  if (!(a <= b)) return 0.0;  // only NaN similarities: nothing is ever accepted, every F1 is 0

  std::vector<ThresholdCounter> counters;
  counters.reserve(sessions.size());
  for (const auto& s : sessions) counters.emplace_back(s);
  auto spread = [&](double t) {
    double lo = std::numeric_limits<double>::infinity();
    double hi = -std::numeric_limits<double>::infinity();
    for (const auto& c : counters) {
      const double f = c.At(t).f1;
      lo = std::min(lo, f);
      hi = std::max(hi, f);
    }
    return hi - lo;
  };
  if (a == b) return spread(a);

  const int n = num_thresholds;
  double area = 0.0;  // in units of the spacing
  double prev = spread(a);
  for (int i = 1; i < n; ++i) {
    // The last threshold is b exactly, so the top-scoring queries are accepted there.
    const double t = i == n - 1 ? b : a + (b - a) * static_cast<double>(i) / static_cast<double>(n - 1);
    const double cur = spread(t);
    area += 0.5 * (prev + cur);
    prev = cur;
  }
  return area / static_cast<double>(n - 1);
}

RetrievalMetrics EvaluateRetrieval(const std::vector<QueryOutcome>& outcomes, std::size_t database_size, int max_n) {
  RetrievalMetrics m;
  m.recall_at_n = RecallAtN(outcomes, max_n);
  m.recall_at_1pct = RecallAtOnePercent(outcomes, database_size);
  m.pr_curve = PrecisionRecallCurve(outcomes);
  m.max_f1 = MaxF1(m.pr_curve);
  m.extended_precision = ExtendedPrecision(m.pr_curve);
  return m;
}

Result<double> Percentile(std::vector<double> values, double p) {
  if (values.empty()) return MakeError("Percentile: no values");
  if (!(p >= 0.0 && p <= 100.0)) return MakeError("Percentile: p must be in [0, 100], got " + std::to_string(p));
  for (double v : values)
    if (std::isnan(v)) return MakeError("Percentile: NaN among the values");
  std::sort(values.begin(), values.end());
  const double rank = p / 100.0 * static_cast<double>(values.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(rank));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  const double frac = rank - static_cast<double>(lo);
  return values[lo] + frac * (values[hi] - values[lo]);
}

Result<LatencySummary> SummarizeLatency(const std::vector<double>& values) {
  if (values.empty()) return MakeError("SummarizeLatency: no values");
  LatencySummary s;
  s.p50 = *Percentile(values, 50.0);
  s.p95 = *Percentile(values, 95.0);
  s.p99 = *Percentile(values, 99.0);
  return s;
}

PoseError ComputePoseError(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
  PoseError e;
  e.translation_m = (estimate.translation() - truth.translation()).norm();
  e.rotation_deg = RotationAngle(estimate, truth) * 180.0 / std::numbers::pi;
  return e;
}

Result<PoseErrorSummary> SummarizePoseErrors(const std::vector<PoseError>& errors) {
  if (errors.empty()) return MakeError("SummarizePoseErrors: no pose errors");
  std::vector<double> t, r;
  t.reserve(errors.size());
  r.reserve(errors.size());
  for (const auto& e : errors) {
    t.push_back(e.translation_m);
    r.push_back(e.rotation_deg);
  }
  PoseErrorSummary s;
  s.count = errors.size();
  s.translation_median_m = *Percentile(t, 50.0);
  s.translation_p95_m = *Percentile(t, 95.0);
  s.rotation_median_deg = *Percentile(r, 50.0);
  s.rotation_p95_deg = *Percentile(r, 95.0);
  return s;
}

Result<PoseErrorSummary> SummarizePoseErrors(const std::vector<Eigen::Isometry3d>& estimates,
                                             const std::vector<Eigen::Isometry3d>& truths) {
  if (estimates.size() != truths.size())
    return MakeError("SummarizePoseErrors: " + std::to_string(estimates.size()) + " estimates but " +
                     std::to_string(truths.size()) + " ground-truth poses");
  std::vector<PoseError> errors;
  errors.reserve(estimates.size());
  for (std::size_t i = 0; i < estimates.size(); ++i) errors.push_back(ComputePoseError(estimates[i], truths[i]));
  return SummarizePoseErrors(errors);
}

double Nees(const Eigen::Isometry3d& estimate, const Eigen::Matrix<double, 6, 6>& covariance,
            const Eigen::Isometry3d& truth) {
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = truth.translation() - estimate.translation();
  const Eigen::AngleAxisd aa(truth.linear() * estimate.linear().transpose());
  e.tail<3>() = aa.angle() * aa.axis();
  return e.dot(covariance.ldlt().solve(e));
}

}  // namespace cairn::eval

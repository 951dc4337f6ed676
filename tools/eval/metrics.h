#pragma once
// Place-recognition evaluation metrics: Recall@N, precision/recall over a
// threshold on the top-1 similarity, max F1, Extended Precision, normalized
// AwC-FT, percentiles and pose-error summaries.
//
// Conventions (shared by every function here):
// - Similarity: each query carries the similarity of its top-1 retrieval in
//   [0, 1], HIGHER = MORE SIMILAR. Convert distances before evaluating, e.g.
//   s = 1 - d for Scan Context's cosine distance.
// - A database entry is a true match of a query when their distance is
//   <= distance_threshold_m (25 m Oxford/PointNetVLAD, 4 m Boreas); distances
//   are planar (x, y) by default, as both conventions use.
// - A query "has a true match" when some database entry is a true match.
// - Recall@N: fraction of the queries that have a true match whose first N
//   ranked entries contain one. Queries without a true match are left out of
//   numerator and denominator.
// - Threshold t on the top-1 similarity (as in the long-term evaluation
//   paper's reference code, Weixin-Ma/PR_Evaluation_Project):
//     accepted (s >= t), top-1 is a true match          -> TP
//     accepted (s >= t), top-1 is not a true match      -> FP
//     rejected (s <  t), query has a true match         -> FN
//     rejected (s <  t), query has no true match        -> TN
//   precision = TP / (TP + FP), recall = TP / (TP + FN), F1 = 2PR / (P + R);
//   all three are 0 when TP = 0. A NaN similarity is never accepted. An
//   accepted wrong top-1 is an FP only (not also an FN), so at the loosest
//   threshold recall is 1 whenever TP > 0 and precision is the fraction of
//   queries whose top-1 is correct. The PR curve, max F1, EP and AwC-FT all
//   use these counts. (VPR-Bench's sklearn-based curve differs only in
//   counting a rejected query whose top-1 is wrong as a TN even when it has a
//   true match.)
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <vector>

#include "common/result.h"

namespace cairn::eval {

// One query's retrieval as produced by a place-recognition pipeline.
struct Query {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // ground truth
  std::vector<int> ranked;                             // database indices, best first
  double similarity = 0.0;                             // of ranked[0]; in [0, 1], higher = more similar
};

struct MatchConfig {
  double distance_threshold_m = 25.0;
  bool planar = true;  // compare x, y only; false uses the full 3D distance
};

// A query reduced to what the metrics need; cheap to build by hand in tests.
struct QueryOutcome {
  bool has_true_match = false;  // some database entry within the threshold
  int first_correct_rank = -1;  // 0-based rank of the first true match in `ranked`, -1 if none
  double similarity = 0.0;      // top-1 similarity
  bool top1_correct() const { return first_correct_rank == 0; }
};

// Ground truth for each query against `database` positions. A query with an
// empty ranked list gets a NaN similarity, so it is rejected at every
// threshold (FN if it has a true match, else TN). Fails on a ranked index
// outside the database, a non-finite similarity or a non-positive threshold.
// Brute force over the database.
Result<std::vector<QueryOutcome>> ClassifyQueries(const std::vector<Query>& queries,
                                                  const std::vector<Eigen::Vector3d>& database,
                                                  const MatchConfig& config = {});

struct RecallCurve {
  std::vector<double> recall;     // recall[n - 1] = Recall@n, n = 1..max_n; 0 when no query has a true match
  std::size_t num_evaluated = 0;  // queries with a true match (the denominator)
};

RecallCurve RecallAtN(const std::vector<QueryOutcome>& outcomes, int max_n);
// N of Recall@1%: max(round(database_size / 100), 1), halves to even
// (Python 3's round(), as the reference scripts): 250 -> 2, 350 -> 4.
int OnePercentN(std::size_t database_size);
double RecallAtOnePercent(const std::vector<QueryOutcome>& outcomes, std::size_t database_size);

struct PrPoint {
  double threshold = 0.0;  // accepted when similarity >= threshold
  double precision = 0.0;
  double recall = 0.0;
  double f1 = 0.0;
  std::size_t tp = 0, fp = 0, fn = 0, tn = 0;
};

PrPoint PrAtThreshold(const std::vector<QueryOutcome>& outcomes, double threshold);
// One point per distinct top-1 similarity, strictest (highest) threshold
// first, so recall is non-decreasing along the curve. Tied similarities are
// accepted or rejected together; a NaN similarity is never accepted. Empty
// for no queries.
std::vector<PrPoint> PrecisionRecallCurve(const std::vector<QueryOutcome>& outcomes);
// Max F1 over the curve's points; 0 for an empty curve.
double MaxF1(const std::vector<PrPoint>& curve);
// EP = (P_R0 + R_P100) / 2 (Ferrarini et al. 2020, as VPR-Bench's
// compute_extendedprecision): P_R0 = precision at the strictest threshold
// (curve.front()), R_P100 = largest recall among points with precision 1,
// taken as 0 when P_R0 < 1. 0 for an empty curve.
double ExtendedPrecision(const std::vector<PrPoint>& curve);

// Normalized AwC-FT (long-term evaluation paper, eq. 1-5). `sessions` holds
// one outcome list per query session, all against the same reference session.
// Thresholds: num_thresholds values uniformly spaced over [a, b], a and b the
// smallest and largest non-NaN similarity over all sessions. At each
// threshold the spread max - min of the sessions' F1; the result is the
// trapezoid area under the spread divided by (b - a), i.e. spacing
// (b - a) / (N - 1). (Eq. 5 and
// its reference code divide by N instead of N - 1, a factor (N - 1) / N that
// is negligible at the default 3000 thresholds.) When a == b the spread at
// that one threshold. 0 for one session. Fails on no sessions, an empty
// session or num_thresholds < 2.
Result<double> NormalizedAwcFt(const std::vector<std::vector<QueryOutcome>>& sessions, int num_thresholds = 3000);

// The F1 curve of one session at given thresholds (for FT-curve plots).
std::vector<double> F1AtThresholds(const std::vector<QueryOutcome>& outcomes, const std::vector<double>& thresholds);

// Everything that derives from one outcome list, for reports.
struct RetrievalMetrics {
  RecallCurve recall_at_n;
  double recall_at_1pct = 0.0;
  std::vector<PrPoint> pr_curve;
  double max_f1 = 0.0;
  double extended_precision = 0.0;
};
RetrievalMetrics EvaluateRetrieval(const std::vector<QueryOutcome>& outcomes, std::size_t database_size,
                                   int max_n = 25);

// p-th percentile, p in [0, 100], linear interpolation between closest ranks
// (numpy's default). Fails on no values, a NaN value or p outside [0, 100].
Result<double> Percentile(std::vector<double> values, double p);

struct LatencySummary {
  double p50 = 0.0, p95 = 0.0, p99 = 0.0;
};
Result<LatencySummary> SummarizeLatency(const std::vector<double>& values);

struct PoseError {
  double translation_m = 0.0;
  double rotation_deg = 0.0;  // angle of the relative rotation
};
PoseError ComputePoseError(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth);

// Normalized estimation error squared of a pose with a 6x6 covariance in its
// parametrisation (map-frame translation, then rotation: R_true = exp(w) R_est).
double Nees(const Eigen::Isometry3d& estimate, const Eigen::Matrix<double, 6, 6>& covariance,
            const Eigen::Isometry3d& truth);
inline constexpr double kNeesBound95 = 12.59;  // chi2(6) 95% quantile

struct PoseErrorSummary {
  std::size_t count = 0;
  double translation_median_m = 0.0, translation_p95_m = 0.0;
  double rotation_median_deg = 0.0, rotation_p95_deg = 0.0;
};
// Translation and rotation are summarized independently (the median
// translation and median rotation may come from different poses).
Result<PoseErrorSummary> SummarizePoseErrors(const std::vector<PoseError>& errors);
Result<PoseErrorSummary> SummarizePoseErrors(const std::vector<Eigen::Isometry3d>& estimates,
                                             const std::vector<Eigen::Isometry3d>& truths);

}  // namespace cairn::eval

// Evaluation metrics against hand-computed cases, and the JSON report and
// curve data read back with nlohmann_json.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <numbers>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "eval/metrics.h"
#include "eval/report.h"
#include "test_util.h"

namespace cairn::eval {
namespace {

QueryOutcome Outcome(double similarity, int first_correct_rank, bool has_true_match) {
  QueryOutcome o;
  o.similarity = similarity;
  o.first_correct_rank = first_correct_rank;
  o.has_true_match = has_true_match;
  return o;
}

// ---------------------------------------------------------------- ground truth

TEST(ClassifyQueries, PlanarAnd3dTruthAndBoundary) {
  // Database: db0 (0,0,0), db1 (10,0,0), db2 (100,0,0), db3 (0,0,30).
  const std::vector<Eigen::Vector3d> db = {{0, 0, 0}, {10, 0, 0}, {100, 0, 0}, {0, 0, 30}};
  std::vector<Query> q(4);
  q[0].position = {1, 0, 0};  // db0 and db3 (planar) within 4 m; ranks db2, db0, db1 -> first correct rank 1
  q[0].ranked = {2, 0, 1};
  q[1].position = {0, 0, 0};  // ranks db3 first: planar distance 0 (correct), 3D distance 30 (wrong)
  q[1].ranked = {3, 1};
  q[2].position = {50, 0, 0};  // nothing within 4 m
  q[2].ranked = {1, 2};
  q[3].position = {14, 0, 0};  // db1 at exactly 4 m: "within" includes the boundary
  q[3].ranked = {1};
  q[3].similarity = 0.7;

  MatchConfig planar;
  planar.distance_threshold_m = 4.0;
  auto p = ClassifyQueries(q, db, planar);
  ASSERT_TRUE(p.ok()) << p.error();
  EXPECT_TRUE((*p)[0].has_true_match);
  EXPECT_EQ((*p)[0].first_correct_rank, 1);
  EXPECT_TRUE((*p)[1].top1_correct());
  EXPECT_FALSE((*p)[2].has_true_match);
  EXPECT_EQ((*p)[2].first_correct_rank, -1);
  EXPECT_TRUE((*p)[3].top1_correct());
  EXPECT_DOUBLE_EQ((*p)[3].similarity, 0.7);

  MatchConfig full = planar;
  full.planar = false;
  auto f = ClassifyQueries(q, db, full);
  ASSERT_TRUE(f.ok()) << f.error();
  EXPECT_TRUE((*f)[1].has_true_match);        // db0 is 0 m away
  EXPECT_EQ((*f)[1].first_correct_rank, -1);  // but neither db3 (30 m) nor db1 (10 m) is
}

TEST(ClassifyQueries, EmptyRankedListIsAlwaysRejected) {
  // q0 retrieved nothing (e.g. an empty index) but has a true match: it must
  // be an FN at every threshold, not an FP at the loosest one.
  const std::vector<Eigen::Vector3d> db = {{0, 0, 0}};
  std::vector<Query> q(2);
  q[0].similarity = 0.0;  // left at the default
  q[1].ranked = {0};
  q[1].similarity = 0.5;
  auto o = ClassifyQueries(q, db);
  ASSERT_TRUE(o.ok()) << o.error();
  EXPECT_TRUE(std::isnan((*o)[0].similarity));
  // Curve: one point (t = 0.5): TP q1, FN q0 -> P 1, R 1/2.
  const auto curve = PrecisionRecallCurve(*o);
  ASSERT_EQ(curve.size(), 1u);
  EXPECT_EQ(curve[0].fp, 0u);
  EXPECT_EQ(curve[0].fn, 1u);
  EXPECT_DOUBLE_EQ(curve[0].recall, 0.5);
  EXPECT_EQ(PrAtThreshold(*o, -1e9).fn, 1u);
  // AwC-FT ignores NaN when finding [a, b]; sessions with only NaN give 0.
  auto awc = NormalizedAwcFt({{(*o)[0]}, {(*o)[0]}}, 10);
  ASSERT_TRUE(awc.ok());
  EXPECT_EQ(*awc, 0.0);
}

TEST(ClassifyQueries, RejectsBadInput) {
  const std::vector<Eigen::Vector3d> db = {{0, 0, 0}};
  std::vector<Query> q(1);
  q[0].ranked = {1};
  EXPECT_FALSE(ClassifyQueries(q, db).ok());  // index 1 outside a 1-entry database
  q[0].ranked = {0};
  q[0].similarity = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(ClassifyQueries(q, db).ok());  // similarity must be finite
  q[0].similarity = 0.5;
  MatchConfig bad;
  bad.distance_threshold_m = 0.0;
  EXPECT_FALSE(ClassifyQueries(q, db, bad).ok());
}

// ---------------------------------------------------------------- Recall@N

std::vector<QueryOutcome> RecallCase() {
  return {
      Outcome(0.9, 0, true),    // q0: hit at rank 0
      Outcome(0.8, 2, true),    // q1: hit at rank 2
      Outcome(0.7, -1, true),   // q2: has a match, not retrieved
      Outcome(0.6, -1, false),  // q3: no match in the database: not counted
      Outcome(0.5, 1, true),    // q4: hit at rank 1
  };
}

TEST(RecallAtN, HandComputed) {
  // Denominator: q0, q1, q2, q4 = 4.
  // R@1 = {q0} = 1/4; R@2 = {q0, q4} = 2/4; R@3 = {q0, q4, q1} = 3/4; R@4 = 3/4 (q2 never).
  const RecallCurve c = RecallAtN(RecallCase(), 4);
  EXPECT_EQ(c.num_evaluated, 4u);
  ASSERT_EQ(c.recall.size(), 4u);
  EXPECT_DOUBLE_EQ(c.recall[0], 0.25);
  EXPECT_DOUBLE_EQ(c.recall[1], 0.5);
  EXPECT_DOUBLE_EQ(c.recall[2], 0.75);
  EXPECT_DOUBLE_EQ(c.recall[3], 0.75);
}

TEST(RecallAtN, OnePercent) {
  // N = max(round(size / 100), 1), halves to even.
  EXPECT_EQ(OnePercentN(0), 1);
  EXPECT_EQ(OnePercentN(40), 1);   // round(0.4) = 0 -> 1
  EXPECT_EQ(OnePercentN(150), 2);  // 1.5 -> 2
  EXPECT_EQ(OnePercentN(250), 2);  // 2.5 -> 2 (to even)
  EXPECT_EQ(OnePercentN(251), 3);
  EXPECT_EQ(OnePercentN(350), 4);  // 3.5 -> 4
  EXPECT_EQ(OnePercentN(10000), 100);
  const auto o = RecallCase();
  EXPECT_DOUBLE_EQ(RecallAtOnePercent(o, 40), 0.25);   // N = 1
  EXPECT_DOUBLE_EQ(RecallAtOnePercent(o, 250), 0.5);   // N = 2
  EXPECT_DOUBLE_EQ(RecallAtOnePercent(o, 300), 0.75);  // N = 3
}

TEST(RecallAtN, NoPositivesAndDegenerateN) {
  const std::vector<QueryOutcome> none = {Outcome(0.9, -1, false), Outcome(0.3, -1, false)};
  const RecallCurve c = RecallAtN(none, 3);
  EXPECT_EQ(c.num_evaluated, 0u);
  EXPECT_EQ(c.recall, std::vector<double>(3, 0.0));
  EXPECT_TRUE(RecallAtN(RecallCase(), 0).recall.empty());
  // A correct rank implies a true match even if the flag was left unset.
  EXPECT_DOUBLE_EQ(RecallAtN({Outcome(0.5, 0, false)}, 1).recall[0], 1.0);
}

// ---------------------------------------------------------------- PR, F1, EP

// Five queries, top-1 similarity descending:
//   a 0.9 correct | b 0.8 wrong, has a match | c 0.7 correct | d 0.6 wrong, no match | e 0.5 correct
// Queries with a true match: a, b, c, e (4).
std::vector<QueryOutcome> PrCase() {
  return {Outcome(0.7, 0, true), Outcome(0.9, 0, true), Outcome(0.5, 0, true), Outcome(0.8, 3, true),
          Outcome(0.6, -1, false)};
}

TEST(PrecisionRecall, HandComputedCurve) {
  // t=0.9: TP a; FN b c e            -> P 1,   R 1/4, F1 0.4
  // t=0.8: TP a, FP b; FN c e        -> P 1/2, R 1/3, F1 0.4
  // t=0.7: TP a c, FP b; FN e        -> P 2/3, R 2/3, F1 2/3
  // t=0.6: TP a c, FP b d; FN e      -> P 1/2, R 2/3, F1 4/7
  // t=0.5: TP a c e, FP b d; FN none -> P 3/5, R 1,   F1 3/4
  const auto curve = PrecisionRecallCurve(PrCase());
  ASSERT_EQ(curve.size(), 5u);
  const double thr[] = {0.9, 0.8, 0.7, 0.6, 0.5};
  const double p[] = {1.0, 0.5, 2.0 / 3.0, 0.5, 0.6};
  const double r[] = {0.25, 1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0, 1.0};
  const double f1[] = {0.4, 0.4, 2.0 / 3.0, 4.0 / 7.0, 0.75};
  for (int i = 0; i < 5; ++i) {
    SCOPED_TRACE(i);
    EXPECT_DOUBLE_EQ(curve[i].threshold, thr[i]);
    EXPECT_NEAR(curve[i].precision, p[i], 1e-12);
    EXPECT_NEAR(curve[i].recall, r[i], 1e-12);
    EXPECT_NEAR(curve[i].f1, f1[i], 1e-12);
  }
  // t=0.6 in full: rejected e has a match (FN); nothing is a TN.
  EXPECT_EQ(curve[3].tp, 2u);
  EXPECT_EQ(curve[3].fp, 2u);
  EXPECT_EQ(curve[3].fn, 1u);
  EXPECT_EQ(curve[3].tn, 0u);
  // t=0.9: d (no match) rejected is the one TN.
  EXPECT_EQ(curve[0].tn, 1u);
  EXPECT_EQ(curve[0].fn, 3u);

  EXPECT_DOUBLE_EQ(MaxF1(curve), 0.75);
  // P_R0 = 1 at t=0.9, the only point with precision 1 has R = 1/4: EP = (1 + 1/4) / 2.
  EXPECT_DOUBLE_EQ(ExtendedPrecision(curve), 0.625);

  // Between curve points the counts are those of the next stricter point.
  const PrPoint mid = PrAtThreshold(PrCase(), 0.75);
  EXPECT_EQ(mid.tp, 1u);
  EXPECT_EQ(mid.fp, 1u);
  EXPECT_EQ(mid.fn, 2u);
  // Above every similarity nothing is accepted: P = R = F1 = 0.
  const PrPoint none = PrAtThreshold(PrCase(), 0.95);
  EXPECT_EQ(none.tp + none.fp, 0u);
  EXPECT_EQ(none.fn, 4u);
  EXPECT_EQ(none.f1, 0.0);
}

TEST(PrecisionRecall, TiesAndImperfectStart) {
  // a 0.9 wrong (has a match), b 0.9 correct, c 0.5 correct: a and b tie, so
  // they are accepted together and the curve has two points.
  //   t=0.9: TP b, FP a; FN c -> P 1/2, R 1/2, F1 1/2
  //   t=0.5: TP b c, FP a     -> P 2/3, R 1,   F1 0.8
  // P_R0 = 1/2 < 1, so R_P100 = 0: EP = 1/4.
  const std::vector<QueryOutcome> o = {Outcome(0.9, 1, true), Outcome(0.9, 0, true), Outcome(0.5, 0, true)};
  const auto curve = PrecisionRecallCurve(o);
  ASSERT_EQ(curve.size(), 2u);
  EXPECT_DOUBLE_EQ(curve[0].precision, 0.5);
  EXPECT_DOUBLE_EQ(curve[0].recall, 0.5);
  EXPECT_NEAR(curve[1].precision, 2.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(curve[1].recall, 1.0);
  EXPECT_NEAR(MaxF1(curve), 0.8, 1e-12);
  EXPECT_DOUBLE_EQ(ExtendedPrecision(curve), 0.25);
}

TEST(PrecisionRecall, WrongTop1AtStrictestThreshold) {
  // The most similar query is wrong: P_R0 = 0 (TP = 0), so EP = 0 although
  // lower thresholds reach precision 2/3.
  const std::vector<QueryOutcome> o = {Outcome(0.95, -1, true), Outcome(0.8, 0, true), Outcome(0.7, 0, true)};
  const auto curve = PrecisionRecallCurve(o);
  EXPECT_EQ(curve.front().precision, 0.0);
  EXPECT_EQ(ExtendedPrecision(curve), 0.0);
  // t=0.7: TP 2, FP 1, FN 0 -> P 2/3, R 1, F1 0.8.
  EXPECT_NEAR(MaxF1(curve), 0.8, 1e-12);
}

TEST(PrecisionRecall, AllCorrect) {
  // Every top-1 correct: precision 1 everywhere, recall 1/3, 2/3, 1: EP = 1, max F1 = 1.
  const std::vector<QueryOutcome> o = {Outcome(0.9, 0, true), Outcome(0.8, 0, true), Outcome(0.7, 0, true)};
  const auto curve = PrecisionRecallCurve(o);
  ASSERT_EQ(curve.size(), 3u);
  EXPECT_NEAR(curve[0].recall, 1.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(ExtendedPrecision(curve), 1.0);
  EXPECT_DOUBLE_EQ(MaxF1(curve), 1.0);
  const auto m = EvaluateRetrieval(o, 100, 5);
  EXPECT_DOUBLE_EQ(m.recall_at_n.recall[0], 1.0);
  EXPECT_DOUBLE_EQ(m.recall_at_1pct, 1.0);
  EXPECT_DOUBLE_EQ(m.max_f1, 1.0);
  EXPECT_DOUBLE_EQ(m.extended_precision, 1.0);
}

TEST(PrecisionRecall, NoPositivesAndEmpty) {
  // No query has a true match: TP is always 0, so P = R = F1 = 0 and EP = 0.
  const std::vector<QueryOutcome> o = {Outcome(0.9, -1, false), Outcome(0.4, -1, false)};
  const auto curve = PrecisionRecallCurve(o);
  ASSERT_EQ(curve.size(), 2u);
  EXPECT_EQ(MaxF1(curve), 0.0);
  EXPECT_EQ(ExtendedPrecision(curve), 0.0);
  EXPECT_EQ(curve.back().fp, 2u);
  EXPECT_TRUE(PrecisionRecallCurve({}).empty());
  EXPECT_EQ(MaxF1({}), 0.0);
  EXPECT_EQ(ExtendedPrecision({}), 0.0);
}

// ---------------------------------------------------------------- AwC-FT

TEST(AwcFt, HandComputedTwoSessions) {
  // Session A: 0.2 correct, 0.8 correct. Session B: 0.2 correct, 0.8 wrong (no match).
  // a = 0.2, b = 0.8; N = 3 thresholds 0.2, 0.5, 0.8.
  //   A: t=0.2 TP 2            -> F1 1
  //      t=0.5, 0.8 TP 1, FN 1 -> P 1, R 1/2, F1 2/3
  //   B: t=0.2 TP 1, FP 1      -> P 1/2, R 1, F1 2/3
  //      t=0.5, 0.8 only the wrong one accepted: TP 0 -> F1 0
  // Spreads 1/3, 2/3, 2/3; trapezoid average over two intervals:
  //   ((1/3 + 2/3)/2 + (2/3 + 2/3)/2) / 2 = (1/2 + 2/3) / 2 = 7/12.
  const std::vector<std::vector<QueryOutcome>> s = {
      {Outcome(0.2, 0, true), Outcome(0.8, 0, true)},
      {Outcome(0.2, 0, true), Outcome(0.8, -1, false)},
  };
  auto awc = NormalizedAwcFt(s, 3);
  ASSERT_TRUE(awc.ok()) << awc.error();
  EXPECT_NEAR(*awc, 7.0 / 12.0, 1e-12);

  // The FT-curves themselves.
  const auto fa = F1AtThresholds(s[0], {0.2, 0.5, 0.8});
  EXPECT_NEAR(fa[0], 1.0, 1e-12);
  EXPECT_NEAR(fa[2], 2.0 / 3.0, 1e-12);

  // N = 5 (0.2, 0.35, 0.5, 0.65, 0.8): spreads 1/3, 2/3, 2/3, 2/3, 2/3:
  //   (1/2 + 2/3 + 2/3 + 2/3) / 4 = 5/8.
  auto awc5 = NormalizedAwcFt(s, 5);
  ASSERT_TRUE(awc5.ok());
  EXPECT_NEAR(*awc5, 5.0 / 8.0, 1e-12);
}

TEST(AwcFt, EdgeCases) {
  const std::vector<QueryOutcome> one = {Outcome(0.2, 0, true), Outcome(0.8, -1, true)};
  auto single = NormalizedAwcFt({one}, 100);
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(*single, 0.0);  // M = 1: no spread
  auto same = NormalizedAwcFt({one, one, one}, 100);
  ASSERT_TRUE(same.ok());
  EXPECT_NEAR(*same, 0.0, 1e-15);  // identical sessions
  // All similarities equal (a == b): the spread at that threshold.
  // A: TP 1 -> F1 1. B: TP 1, FP 1 -> F1 2/3.
  auto flat = NormalizedAwcFt({{Outcome(0.5, 0, true)}, {Outcome(0.5, 0, true), Outcome(0.5, -1, false)}}, 10);
  ASSERT_TRUE(flat.ok());
  EXPECT_NEAR(*flat, 1.0 / 3.0, 1e-12);
  EXPECT_FALSE(NormalizedAwcFt({}, 10).ok());
  EXPECT_FALSE(NormalizedAwcFt({one, {}}, 10).ok());
  EXPECT_FALSE(NormalizedAwcFt({one, one}, 1).ok());
}

// ---------------------------------------------------------------- percentiles, pose errors

TEST(Percentile, LinearInterpolation) {
  // Sorted 1 2 3 4; rank = p/100 * 3.
  const std::vector<double> v = {4, 1, 3, 2};
  EXPECT_DOUBLE_EQ(*Percentile(v, 50), 2.5);   // rank 1.5
  EXPECT_DOUBLE_EQ(*Percentile(v, 95), 3.85);  // rank 2.85
  EXPECT_DOUBLE_EQ(*Percentile(v, 0), 1.0);
  EXPECT_DOUBLE_EQ(*Percentile(v, 100), 4.0);
  EXPECT_DOUBLE_EQ(*Percentile({7.0}, 99), 7.0);
  EXPECT_FALSE(Percentile({}, 50).ok());
  EXPECT_FALSE(Percentile(v, 101).ok());
  EXPECT_FALSE(Percentile(v, std::nan("")).ok());
  auto l = SummarizeLatency(v);
  ASSERT_TRUE(l.ok());
  EXPECT_DOUBLE_EQ(l->p50, 2.5);
  EXPECT_NEAR(l->p99, 3.97, 1e-12);  // rank 2.97
  EXPECT_FALSE(SummarizeLatency({}).ok());
}

TEST(PoseErrors, ErrorAndSummary) {
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d est = Eigen::Isometry3d::Identity();
  est.translation() = Eigen::Vector3d(3, 4, 0);
  est.linear() = Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const PoseError e = ComputePoseError(est, truth);
  EXPECT_NEAR(e.translation_m, 5.0, 1e-12);
  EXPECT_NEAR(e.rotation_deg, 90.0, 1e-9);

  // Translations 1..5 m, rotations 10..50 deg: median rank 2 -> 3 m / 30 deg;
  // p95 rank 3.8 -> 4.8 m / 48 deg.
  std::vector<PoseError> errors;
  for (int i = 1; i <= 5; ++i) errors.push_back({static_cast<double>(i), 10.0 * i});
  auto s = SummarizePoseErrors(errors);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->count, 5u);
  EXPECT_DOUBLE_EQ(s->translation_median_m, 3.0);
  EXPECT_NEAR(s->translation_p95_m, 4.8, 1e-12);
  EXPECT_DOUBLE_EQ(s->rotation_median_deg, 30.0);
  EXPECT_NEAR(s->rotation_p95_deg, 48.0, 1e-12);
  EXPECT_FALSE(SummarizePoseErrors(std::vector<PoseError>{}).ok());

  auto from_poses = SummarizePoseErrors(std::vector<Eigen::Isometry3d>{est}, std::vector<Eigen::Isometry3d>{truth});
  ASSERT_TRUE(from_poses.ok());
  EXPECT_NEAR(from_poses->translation_median_m, 5.0, 1e-12);
  EXPECT_FALSE(SummarizePoseErrors(std::vector<Eigen::Isometry3d>{est}, std::vector<Eigen::Isometry3d>{}).ok());
}

// ---------------------------------------------------------------- JSON report

VariantReport SampleReport() {
  VariantReport r;
  r.benchmark = "sim-boreas";
  r.descriptor = "scan_context";
  r.rerank = "trigger";
  r.database_size = 1200;
  r.queries = 800;
  ConditionMetrics m;
  m.recall_at_1 = 0.9;
  m.recall_at_5 = 0.95;
  m.recall_at_10 = 0.97;
  m.recall_at_1pct = 0.98;
  m.max_f1 = 0.91;
  m.extended_precision = 0.75;
  m.awc_ft = 0.12;
  m.pose_error_m_median = 0.2;
  m.pose_error_deg_median = 0.5;
  m.pose_error_m_p95 = 0.8;
  m.pose_error_deg_p95 = 2.0;
  m.trigger_ratio = 0.33;
  m.reliable_ratio = 0.8;
  m.reliable_wrong_ratio = 0.01;
  m.nees_within_bound = 0.92;
  for (const char* t : {"25m", "4m"})
    for (const char* c : {"clean", "yaw30", "yaw180", "down50", "down80", "outliers256"}) r.results[t][c] = m;
  r.results["4m"]["yaw180"].recall_at_1 = 0.4;
  r.latency_ms = {10.0, 15.0, 20.0};
  r.stage_latency_ms["descriptor"] = {3.8, 4.0, 4.5};
  r.stage_latency_ms["rerank"] = {6.0, 7.0, 9.5};
  r.index_memory_bytes = 123456789;
  r.bytes_per_submap = 1024.5;
  return r;
}

std::set<std::string> Keys(const nlohmann::json& j) {
  std::set<std::string> k;
  for (const auto& [key, value] : j.items()) k.insert(key);
  return k;
}

TEST(Report, ExactKeysAndRoundTrip) {
  test::TempDir dir;
  VariantReport a = SampleReport();
  VariantReport b = SampleReport();
  b.descriptor = "retriever";
  b.rerank = "none";
  b.results["25m"]["clean"].pose_error_m_median = std::numeric_limits<double>::quiet_NaN();
  const std::string path = dir.file("report.json");
  const Status s = WriteReport({a, b}, path);
  ASSERT_TRUE(s.ok()) << s.error();
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));

  std::ifstream in(path);
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(Keys(j[0]),
            (std::set<std::string>{"benchmark", "descriptor", "rerank", "database_size", "queries", "results",
                                   "latency_ms", "stage_latency_ms", "index_memory_bytes", "bytes_per_submap"}));
  EXPECT_EQ(j[0]["benchmark"], "sim-boreas");
  EXPECT_EQ(j[0]["descriptor"], "scan_context");
  EXPECT_EQ(j[0]["rerank"], "trigger");
  EXPECT_EQ(j[0]["database_size"], 1200);
  EXPECT_TRUE(j[0]["database_size"].is_number_integer());
  EXPECT_EQ(j[0]["queries"], 800);
  EXPECT_EQ(j[0]["index_memory_bytes"], 123456789);
  EXPECT_DOUBLE_EQ(j[0]["bytes_per_submap"].get<double>(), 1024.5);
  EXPECT_EQ(Keys(j[0]["results"]), (std::set<std::string>{"25m", "4m"}));
  EXPECT_EQ(Keys(j[0]["results"]["4m"]),
            (std::set<std::string>{"clean", "yaw30", "yaw180", "down50", "down80", "outliers256"}));
  const auto& clean = j[0]["results"]["25m"]["clean"];
  EXPECT_EQ(Keys(clean),
            (std::set<std::string>{"recall_at_1", "recall_at_5", "recall_at_10", "recall_at_1pct", "max_f1",
                                   "extended_precision", "awc_ft", "pose_error_m_median", "pose_error_deg_median",
                                   "pose_error_m_p95", "pose_error_deg_p95", "trigger_ratio", "reliable_ratio",
                                   "reliable_wrong_ratio", "nees_within_bound", "pose_success_fine",
                                   "pose_success_medium", "pose_success_coarse", "reliable_error_m_median",
                                   "reliable_error_deg_median", "reliable_wrong_5m_ratio"}));
  EXPECT_DOUBLE_EQ(clean["recall_at_1"].get<double>(), 0.9);
  EXPECT_DOUBLE_EQ(clean["reliable_wrong_ratio"].get<double>(), 0.01);
  EXPECT_DOUBLE_EQ(clean["trigger_ratio"].get<double>(), 0.33);
  EXPECT_DOUBLE_EQ(j[0]["results"]["4m"]["yaw180"]["recall_at_1"].get<double>(), 0.4);
  EXPECT_EQ(Keys(j[0]["latency_ms"]), (std::set<std::string>{"p50", "p95", "p99"}));
  EXPECT_DOUBLE_EQ(j[0]["latency_ms"]["p99"].get<double>(), 20.0);
  EXPECT_EQ(Keys(j[0]["stage_latency_ms"]), (std::set<std::string>{"descriptor", "rerank"}));
  EXPECT_DOUBLE_EQ(j[0]["stage_latency_ms"]["descriptor"]["p50"].get<double>(), 3.8);
  EXPECT_TRUE(j[1]["results"]["25m"]["clean"]["pose_error_m_median"].is_null());  // NaN -> null

  auto back = ReadReport(path);
  ASSERT_TRUE(back.ok()) << back.error();
  ASSERT_EQ(back->size(), 2u);
  EXPECT_EQ((*back)[0], a);
  EXPECT_TRUE(std::isnan((*back)[1].results["25m"]["clean"].pose_error_m_median));
  EXPECT_EQ((*back)[1].descriptor, "retriever");
  EXPECT_DOUBLE_EQ((*back)[1].results["25m"]["clean"].recall_at_1, 0.9);
}

TEST(Report, ReaderNamesWhatIsWrong) {
  nlohmann::json j = nlohmann::json::parse(ReportToJson({SampleReport()}));
  j[0]["results"]["4m"]["down50"].erase("max_f1");
  auto r = ReportFromJson(j.dump());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("[0].results.4m.down50"), std::string::npos) << r.error();
  EXPECT_NE(r.error().find("max_f1"), std::string::npos) << r.error();
  EXPECT_FALSE(ReportFromJson("{not json").ok());
  EXPECT_FALSE(ReportFromJson("{}").ok());  // not a list
  EXPECT_FALSE(ReadReport("/nonexistent/report.json").ok());
  auto empty = ReportFromJson("[]");
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->empty());
}

// ---------------------------------------------------------------- curve data

std::vector<double> Doubles(const nlohmann::json& list) {
  std::vector<double> out;
  for (const auto& v : list) out.push_back(v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>());
  return out;
}

TEST(Curves, WritesEveryColumnAndReadsBack) {
  test::TempDir dir;
  EvalCurves curves;
  curves.benchmark = "sim-boreas";
  curves.database = {Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(10.0, -2.5), Eigen::Vector2d(20.0, 4.0)};
  CurveSet c;
  c.variant = "retriever/trigger";
  c.descriptor = "retriever";
  c.rerank = "trigger";
  c.match_threshold = "25m";
  c.condition = "yaw180";
  c.pr_curve = PrecisionRecallCurve(PrCase());  // thresholds 0.9 .. 0.5, hand-checked above
  c.recall_at_n.recall = {0.5, 0.75, std::numeric_limits<double>::quiet_NaN()};
  c.recall_at_n.num_evaluated = 4;
  c.queries = {{Eigen::Vector2d(1.5, 2.0), RouteOutcome::kCorrect},
               {Eigen::Vector2d(-3.0, 7.25), RouteOutcome::kWrong},
               {Eigen::Vector2d(9.0, 0.5), RouteOutcome::kRejected}};
  CurveSet empty;  // a condition where nothing was evaluated still writes every key
  empty.variant = "none";
  empty.match_threshold = "4m";
  empty.condition = "clean";
  curves.curves = {c, empty};
  const std::string path = dir.file("sim-boreas-curves.json");
  const Status s = WriteCurves(curves, path);
  ASSERT_TRUE(s.ok()) << s.error();
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));

  std::ifstream in(path);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(Keys(j), (std::set<std::string>{"format", "version", "benchmark", "database", "curves"}));
  EXPECT_EQ(j["format"], "cairn-eval-curves");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["benchmark"], "sim-boreas");
  EXPECT_EQ(Doubles(j["database"]["x"]), (std::vector<double>{0.0, 10.0, 20.0}));
  EXPECT_EQ(Doubles(j["database"]["y"]), (std::vector<double>{0.0, -2.5, 4.0}));
  ASSERT_EQ(j["curves"].size(), 2u);

  const auto& e = j["curves"][0];
  EXPECT_EQ(Keys(e), (std::set<std::string>{"variant", "descriptor", "rerank", "match_threshold", "condition", "pr",
                                            "recall_at_n", "queries"}));
  EXPECT_EQ(e["variant"], "retriever/trigger");
  EXPECT_EQ(e["descriptor"], "retriever");
  EXPECT_EQ(e["rerank"], "trigger");
  EXPECT_EQ(e["match_threshold"], "25m");
  EXPECT_EQ(e["condition"], "yaw180");
  EXPECT_EQ(Keys(e["pr"]), (std::set<std::string>{"threshold", "precision", "recall"}));
  const std::vector<double> thr = Doubles(e["pr"]["threshold"]), p = Doubles(e["pr"]["precision"]),
                            r = Doubles(e["pr"]["recall"]);
  ASSERT_EQ(thr.size(), c.pr_curve.size());
  ASSERT_EQ(p.size(), c.pr_curve.size());
  ASSERT_EQ(r.size(), c.pr_curve.size());
  for (std::size_t i = 0; i < c.pr_curve.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_DOUBLE_EQ(thr[i], c.pr_curve[i].threshold);
    EXPECT_DOUBLE_EQ(p[i], c.pr_curve[i].precision);
    EXPECT_DOUBLE_EQ(r[i], c.pr_curve[i].recall);
  }
  EXPECT_DOUBLE_EQ(thr.front(), 0.9);  // strictest first
  EXPECT_DOUBLE_EQ(r.back(), 1.0);

  EXPECT_EQ(Keys(e["recall_at_n"]), (std::set<std::string>{"n", "recall", "num_evaluated"}));
  EXPECT_EQ(e["recall_at_n"]["n"], (nlohmann::json{1, 2, 3}));
  EXPECT_TRUE(e["recall_at_n"]["n"][0].is_number_integer());
  EXPECT_DOUBLE_EQ(e["recall_at_n"]["recall"][1].get<double>(), 0.75);
  EXPECT_TRUE(e["recall_at_n"]["recall"][2].is_null());  // NaN -> null
  EXPECT_EQ(e["recall_at_n"]["num_evaluated"], 4);

  EXPECT_EQ(Keys(e["queries"]), (std::set<std::string>{"x", "y", "outcome"}));
  EXPECT_EQ(Doubles(e["queries"]["x"]), (std::vector<double>{1.5, -3.0, 9.0}));
  EXPECT_EQ(Doubles(e["queries"]["y"]), (std::vector<double>{2.0, 7.25, 0.5}));
  EXPECT_EQ(e["queries"]["outcome"], (nlohmann::json{"correct", "wrong", "rejected"}));

  const auto& z = j["curves"][1];
  EXPECT_EQ(z["variant"], "none");
  EXPECT_EQ(z["match_threshold"], "4m");
  EXPECT_TRUE(z["pr"]["recall"].is_array());
  EXPECT_TRUE(z["pr"]["recall"].empty());
  EXPECT_TRUE(z["recall_at_n"]["n"].empty());
  EXPECT_EQ(z["recall_at_n"]["num_evaluated"], 0);
  EXPECT_TRUE(z["queries"]["outcome"].is_array());
  EXPECT_TRUE(z["queries"]["outcome"].empty());

  EXPECT_FALSE(WriteCurves(curves, dir.file("no/such/dir/curves.json")).ok());
}

}  // namespace
}  // namespace cairn::eval

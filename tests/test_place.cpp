#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <set>

#include "codec/draco_codec.h"
#include "codec/packed_codec.h"
#include "descriptors/scan_context.h"
#include "index/descriptor_index.h"
#include "learned/gemm.h"
#include "index/inverted_index.h"
#include "io/kitti.h"
#include "kitti_place.h"
#include "localize/camera_localizer.h"
#include "localize/localizer.h"
#include "map/platform.h"
#include "registration/gicp.h"
#include "registration/gicp_blob.h"
#include "registration/umeyama.h"
#include "rerank/spectral.h"
#include "test_util.h"

namespace cairn {
namespace {

using test::Kitti;
using test::ReferenceIcp;
using test::Transform;
using test::YawPose;

double WrapDeg(double a) {
  while (a > 180) a -= 360;
  while (a <= -180) a += 360;
  return a;
}

TEST(ScanContext, InvariantToYawAndRecoversIt) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  const PointCloud& scan = Kitti("000720.bin");
  ScanContextConfig cfg;
  cfg.ring_key_harmonics = 6;
  const ScanContext base = ComputeScanContext(scan, cfg);
  for (double yaw_deg : {6.0, 42.0, 90.0, -135.0, 177.0}) {
    // The query frame is rotated by yaw: points appear rotated by -yaw.
    const ScanContext q = ComputeScanContext(Transform(scan, YawPose(-yaw_deg * M_PI / 180)), cfg);
    // Exact for whole-sector rotations; otherwise points move between bins.
    const bool whole_sectors = std::fmod(std::abs(yaw_deg), 6.0) == 0.0;
    EXPECT_LT((q.ring_key - base.ring_key).norm(), whole_sectors ? 0.02f : 0.15f) << yaw_deg;
    const ScanContextMatch m = MatchScanContext(q, base, cfg);
    EXPECT_LT(m.distance, 0.15f) << yaw_deg;  // worst case: half a sector out of phase
    EXPECT_LE(std::abs(WrapDeg(m.yaw_rad * 180 / M_PI - yaw_deg)), 6.0 + 1e-6) << yaw_deg;
    const ScanContextMatch ex = MatchScanContextExhaustive(q, base);
    EXPECT_LE(ex.distance, m.distance + 1e-6f);
  }
  // A different place is farther than any rotation of the same one.
  const ScanContext other = ComputeScanContext(Transform(scan, YawPose(0, {60, 0, 0})), cfg);
  EXPECT_GT(MatchScanContext(other, base, cfg).distance, 0.2f);
}

// The exhaustive match is the definition, term for term: the mean column
// cosine at every shift, with empty columns skipped; the same floats as a
// plain implementation of it. Descriptors of another layout never match.
TEST(ScanContext, ExhaustiveMatchIsTheMeanColumnCosineAtTheBestShift) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  const ScanContext a = ComputeScanContext(Kitti("000720.bin"));
  const ScanContext b = ComputeScanContext(Kitti("001500.bin"));
  const int sectors = static_cast<int>(a.bins.cols());
  float best = 1.f;
  int best_shift = 0;
  for (int shift = 0; shift < sectors; ++shift) {
    double sum = 0;
    int used = 0;
    for (int j = 0; j < sectors; ++j) {
      const Eigen::VectorXf qa = b.bins.col((j + shift) % sectors), cb = a.bins.col(j);
      if (qa.norm() == 0.f || cb.norm() == 0.f) continue;
      sum += qa.dot(cb) / (qa.norm() * cb.norm());
      ++used;
    }
    const float d = used ? static_cast<float>(1.0 - sum / used) : 1.f;
    if (d < best) best = d, best_shift = shift;
  }
  const ScanContextMatch m = MatchScanContextExhaustive(b, a);
  EXPECT_EQ(m.distance, best);
  EXPECT_EQ(m.shift, best_shift);
  EXPECT_LT(best, 0.5f);  // the loop pair: the same place
  ScanContext narrow = a;
  narrow.bins = a.bins.leftCols(sectors / 2);
  narrow.sector_key = a.sector_key.head(sectors / 2);
  EXPECT_EQ(MatchScanContext(narrow, a).distance, 1.f);
  EXPECT_EQ(MatchScanContextExhaustive(a, narrow).distance, 1.f);
}

TEST(ScanContext, SerializeRoundTrip) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  const ScanContext sc = ComputeScanContext(Kitti("000720.bin"));
  auto back = DeserializeScanContext(SerializeScanContext(sc, 80.f));
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_LT((back->bins - sc.bins).cwiseAbs().maxCoeff(), 0.0626f);
  EXPECT_LT(MatchScanContextExhaustive(*back, sc).distance, 1e-3f);
  EXPECT_FALSE(DeserializeScanContext("SCX1").ok());
  std::string bad = SerializeScanContext(sc, 80.f);
  bad.pop_back();
  EXPECT_FALSE(DeserializeScanContext(bad).ok());
}

TEST(Spectral, PowerIterationMatchesDenseSolver) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  Eigen::MatrixXf m(60, 60);
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j <= i; ++j) m(i, j) = m(j, i) = (i == j) ? 0.f : u(rng) * u(rng);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXf> es(m);
  Eigen::VectorXf dense = es.eigenvectors().col(59);
  if (dense.sum() < 0) dense = -dense;
  const Eigen::VectorXf v = LeadingEigenvector(m, 50);
  EXPECT_LT((v - dense).cwiseAbs().maxCoeff(), 1e-4f);
  EXPECT_NEAR(v.dot(m * v), es.eigenvalues()(59), 1e-3f);
}

TEST(Spectral, FindsTheConsistentCorrespondences) {
  // 60 keypoints seen in two frames related by a rigid motion; the first 40
  // carry matching features, the last 20 features that match wrong points.
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-20, 20);
  LocalFeatures a, b;
  const int n = 60, dim = 8;
  a.features.resize(n, dim);
  b.features.resize(n, dim);
  const Eigen::Isometry3f t = YawPose(0.7, {3, -2, 0.1}).cast<float>();
  for (int i = 0; i < n; ++i) {
    a.keypoints.emplace_back(u(rng), u(rng), 0.1f * u(rng));
    b.keypoints.push_back(t * a.keypoints.back());
  }
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXf f = Eigen::VectorXf::Zero(dim);
    f[i % dim] = 1.f;
    f[(i / dim) % dim] += 0.5f * (i / dim + 1);
    a.features.row(i) = f.normalized();
  }
  for (int i = 0; i < n; ++i) b.features.row(i) = a.features.row(i < 40 ? i : (i * 7) % 40);
  // The wrong rows of b copy a correct row, so they compete; give the
  // outlier queries features that match b's outlier rows.
  for (int i = 40; i < n; ++i) a.features.row(i) = b.features.row((i - 40 + 5) % 20 + 40);
  const Verification v = VerifySpectral(a, b, {0.5f, 20, 0});
  ASSERT_EQ(v.correspondences.size(), static_cast<size_t>(n));
  int true_inliers = 0;
  for (int idx : v.inliers) {
    const auto& c = v.correspondences[idx];
    true_inliers += (c.query == c.candidate);
  }
  EXPECT_GE(true_inliers, 38);
  EXPECT_LE(static_cast<int>(v.inliers.size()) - true_inliers, 1);
  // Scrambled keypoints: no consistent set, low score.
  LocalFeatures scrambled = b;
  for (auto& k : scrambled.keypoints) k = Eigen::Vector3f(u(rng), u(rng), 0.f);
  EXPECT_LT(VerifySpectral(a, scrambled, {0.5f, 20, 0}).score, 0.5f * v.score);
}

// The trigger's gate on verified candidates in descriptor order: places
// 0 (the top-1's), 1, 2; candidates 0-1 in place 0, 2-3 in place 1, the rest in place 2.
std::vector<Candidate> Verified(const std::vector<float>& scores) {
  std::vector<Candidate> c(scores.size());
  for (size_t i = 0; i < c.size(); ++i) {
    c[i].descriptor_distance = 0.1f + 0.01f * static_cast<float>(i);
    c[i].verification_score = scores[i];
  }
  return c;
}

TEST(Trigger, FiresOnlyForAPlaceTheFeaturesSingleOut) {
  const std::vector<int> place = {0, 0, 1, 1, 2, 2, 2};
  LocalizerConfig ungated;
  ungated.trigger.margin = 0.f;
  ungated.trigger.min_separation = 0.f;
  const LocalizerConfig gated;  // the defaults
  ASSERT_GT(gated.trigger.min_separation, 1.f);

  // Flat scores, as across sensors: place 1 wins by a hair. Ungated, that
  // hair reranks; gated, the descriptor order stands.
  const auto flat = Verified({0.040f, 0.038f, 0.046f, 0.041f, 0.039f, 0.042f, 0.037f});
  EXPECT_EQ(TriggerChallenger(flat, place, ungated.trigger, ungated.descriptor_weight), 1);
  EXPECT_EQ(TriggerChallenger(flat, place, gated.trigger, gated.descriptor_weight), 0);

  // Place 2 holds a candidate whose consistency stands out of the top-k: it takes the top rank.
  const auto standout = Verified({0.040f, 0.038f, 0.046f, 0.041f, 0.039f, 0.160f, 0.037f});
  EXPECT_EQ(TriggerChallenger(standout, place, gated.trigger, gated.descriptor_weight), 2);
  EXPECT_EQ(TriggerChallenger(standout, place, ungated.trigger, ungated.descriptor_weight), 2);

  // The top-1's own place is the most consistent: nothing to do, gated or not.
  const auto top_best = Verified({0.160f, 0.038f, 0.046f, 0.041f, 0.039f, 0.042f, 0.037f});
  EXPECT_EQ(TriggerChallenger(top_best, place, gated.trigger, gated.descriptor_weight), 0);
  EXPECT_EQ(TriggerChallenger(top_best, place, ungated.trigger, ungated.descriptor_weight), 0);

  // A standout that beats the top-1's place by less than the margin does not rerank.
  LocalizerConfig wide = gated;
  wide.trigger.margin = 0.2f;
  EXPECT_EQ(TriggerChallenger(standout, place, wide.trigger, wide.descriptor_weight), 0);
  // One place only, or one candidate: nothing to rerank.
  EXPECT_EQ(TriggerChallenger(Verified({0.2f, 0.1f}), {0, 0}, ungated.trigger, ungated.descriptor_weight), 0);
  EXPECT_EQ(TriggerChallenger(Verified({0.2f}), {0}, ungated.trigger, ungated.descriptor_weight), 0);
}

TEST(Trigger, SmallSpacePlatformsTakeTheirOwnGate) {
  const TriggerConfig configured;
  const TriggerConfig car = PlatformTrigger(configured, PlatformPreset("car").value());
  const TriggerConfig handheld = PlatformTrigger(configured, PlatformPreset("handheld").value());
  EXPECT_EQ(car.margin, configured.margin);
  EXPECT_EQ(car.min_separation, configured.min_separation);
  EXPECT_LT(handheld.min_separation, car.min_separation);
  // A place 1.7x the top-k median: it stands out enough for one sensor in
  // small spaces, not for a car's fleet of sensors.
  const std::vector<int> place = {0, 0, 1, 1, 2, 2, 2};
  const auto mild = Verified({0.040f, 0.038f, 0.046f, 0.041f, 0.039f, 0.068f, 0.037f});
  EXPECT_EQ(TriggerChallenger(mild, place, car, 0.1f), 0);
  EXPECT_EQ(TriggerChallenger(mild, place, handheld, 0.1f), 2);
}

TEST(Umeyama, RecoversKnownTransforms) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-10, 10);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
    const Pose t = PoseFromQuaternion(q, {u(rng), u(rng), u(rng)});
    std::vector<Eigen::Vector3d> src, dst;
    std::vector<double> w;
    for (int i = 0; i < 30; ++i) {
      src.emplace_back(u(rng), u(rng), u(rng));
      dst.push_back(t * src.back());
      w.push_back(1.0);
    }
    for (int i = 0; i < 10; ++i) {  // gross outliers with zero weight
      src.emplace_back(u(rng), u(rng), u(rng));
      dst.emplace_back(u(rng), u(rng), u(rng));
      w.push_back(0.0);
    }
    auto est = WeightedUmeyama(src, dst, w);
    ASSERT_TRUE(est.ok()) << est.error();
    EXPECT_LT((est->matrix() - t.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  }
  EXPECT_FALSE(WeightedUmeyama({{0, 0, 0}, {1, 0, 0}}, {{0, 0, 0}, {1, 0, 0}}, {1, 1}).ok());
  EXPECT_FALSE(WeightedUmeyama({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {1, 1, 1}).ok());
}

TEST(Gicp, RecoversAKnownPoseOnARealScan) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  const PointCloud& scan = Kitti("000720.bin");
  const Pose truth = PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(0.12, Eigen::Vector3d::UnitZ()) *
                                                           Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX())),
                                        {0.8, -0.5, 0.1});
  // source = scan seen from a frame displaced by truth^-1: aligning it back gives truth.
  const GicpConfig cfg;
  const GicpCloud target = PrepareGicpCloud(scan, cfg);
  const GicpCloud source = PrepareGicpCloud(Transform(scan, truth.inverse()), cfg);
  const GicpResult r = AlignGicp(source, target, Pose::Identity(), cfg);
  EXPECT_TRUE(r.converged);
  EXPECT_LT((r.pose.translation() - truth.translation()).norm(), 0.05);
  EXPECT_LT(RotationAngle(r.pose, truth) * 180 / M_PI, 0.2);
  EXPECT_GT(r.fitness, 0.9);
  const auto cov = CovarianceFromGicp(r);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(cov);
  EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
}

// The registration target stored at ingest aligns a scan as the target
// prepared from the geometry does, and a blob of another voxel or a damaged
// one is refused (the caller then prepares from the geometry).
TEST(Gicp, AStoredTargetAlignsAsThePreparedOne) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  const PointCloud& scan = Kitti("000720.bin");
  const GicpConfig cfg;
  const GicpCloud prepared = PrepareGicpCloud(scan, cfg);
  auto serialized = SerializeGicpCloud(prepared, cfg.voxel_m);
  ASSERT_TRUE(serialized.ok()) << serialized.error();
  const std::string blob = *serialized;
  auto stored = DeserializeGicpCloud(blob, cfg.voxel_m);
  ASSERT_TRUE(stored.ok()) << stored.error();
  ASSERT_EQ(stored->points.size(), prepared.points.size());
  EXPECT_LT(double(blob.size()), 12.0 * double(prepared.points.size())) << "bytes per point";
  for (size_t i = 0; i < prepared.points.size(); ++i) {
    ASSERT_LE((stored->points[i] - prepared.points[i]).norm(), 0.02f) << i;  // order kept
    ASSERT_LE((stored->normals[i] - prepared.normals[i]).norm(), 1e-3f) << i;
    ASSERT_LE((stored->covariances[i] - prepared.covariances[i]).cwiseAbs().maxCoeff(), 1e-3f) << i;
  }
  const Pose truth = PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ())),
                                        {1.2, -0.4, 0.05});
  const GicpCloud source = PrepareGicpCloud(Transform(scan, truth.inverse()), cfg);
  const GicpResult a = AlignGicp(source, prepared, Pose::Identity(), cfg);
  const GicpResult b = AlignGicp(source, *stored, Pose::Identity(), cfg);
  EXPECT_TRUE(a.converged && b.converged);
  EXPECT_LT((b.pose.translation() - truth.translation()).norm(), 0.05);
  EXPECT_LT((b.pose.translation() - a.pose.translation()).norm(), 0.02);
  EXPECT_LT(RotationAngle(a.pose, b.pose) * 180 / M_PI, 0.05);
  EXPECT_NEAR(b.fitness, a.fitness, 0.01);

  auto other_voxel = DeserializeGicpCloud(blob, 0.5f);
  ASSERT_FALSE(other_voxel.ok());
  EXPECT_NE(other_voxel.error().find("voxels"), std::string::npos) << other_voxel.error();
  EXPECT_FALSE(DeserializeGicpCloud(blob.substr(0, blob.size() - 5), cfg.voxel_m).ok());
  std::string flipped = blob;
  flipped[16 + kPackedHeaderBytes + 10] ^= 0x21;  // inside the packed points: their CRC fails
  EXPECT_FALSE(DeserializeGicpCloud(flipped, cfg.voxel_m).ok());
  EXPECT_FALSE(DeserializeGicpCloud("RGC1", cfg.voxel_m).ok());
}

// The index's AVX2 distance (where this CPU has it) against the sum in
// double: within float rounding for every length the index may use.
TEST(DescriptorIndex, Avx2DistanceIsTheSquaredL2Distance) {
  if (!nn::GemmAvx2Available()) GTEST_SKIP() << "this CPU has no AVX2 + FMA";
  std::mt19937 rng(5);
  std::normal_distribution<float> g;
  for (size_t dim : {8u, 16u, 24u, 64u, 256u, 1000u}) {
    std::vector<float> a(dim), b(dim);
    for (size_t i = 0; i < dim; ++i) a[i] = g(rng), b[i] = g(rng);
    double ref = 0;
    for (size_t i = 0; i < dim; ++i) ref += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
    EXPECT_NEAR(nn::L2SqrAvx2(a.data(), b.data(), &dim), ref, 1e-5 * ref) << dim;
    EXPECT_EQ(nn::L2SqrAvx2(a.data(), a.data(), &dim), 0.f) << dim;
  }
}

TEST(DescriptorIndex, AnnMatchesExactAndPersists) {
  std::mt19937 rng(6);
  std::normal_distribution<float> g;
  const int dim = 20, n = 3000;
  DescriptorIndex index(dim);
  std::vector<Eigen::VectorXf> centers(30);
  for (auto& c : centers) c = Eigen::VectorXf::NullaryExpr(dim, [&] { return 5 * g(rng); });
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXf v = centers[i % 30] + Eigen::VectorXf::NullaryExpr(dim, [&] { return g(rng); });
    ASSERT_TRUE(index.Add("s/" + std::to_string(i), v).ok());
  }
  EXPECT_EQ(index.size(), static_cast<size_t>(n));
  EXPECT_FALSE(index.Add("bad", Eigen::VectorXf::Zero(3)).ok());
  size_t hits = 0, total = 0;
  for (int q = 0; q < 50; ++q) {
    const Eigen::VectorXf v = centers[q % 30] + Eigen::VectorXf::NullaryExpr(dim, [&] { return g(rng); });
    const auto ann = index.Search(v, 25), exact = index.SearchExact(v, 25);
    ASSERT_EQ(exact.size(), 25u);
    std::set<uint32_t> truth;
    for (const auto& e : exact) truth.insert(e.label);
    for (const auto& a : ann) hits += truth.count(a.label);
    total += 25;
    for (size_t i = 1; i < exact.size(); ++i) EXPECT_LE(exact[i - 1].distance, exact[i].distance);
  }
  EXPECT_GE(static_cast<double>(hits) / total, 0.98);
  ASSERT_TRUE(index.Remove("s/7").ok());
  EXPECT_FALSE(index.Remove("s/7").ok());
  EXPECT_EQ(index.label("s/7"), -1);
  test::TempDir dir;
  ASSERT_TRUE(index.Save(dir.file("idx")).ok());
  auto back = DescriptorIndex::Load(dir.file("idx"));
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back->size(), index.size());
  const Eigen::VectorXf probe = centers[3];
  const auto a = index.Search(probe, 10), b = back->Search(probe, 10);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(index.id(a[i].label), back->id(b[i].label));
  EXPECT_FALSE(DescriptorIndex::Load(dir.file("missing")).ok());

  // Without a graph every search is the exact one, through removals and a save.
  HnswConfig exact_only;
  exact_only.graph = false;
  DescriptorIndex exact(dim, exact_only);
  for (int i = 0; i < 500; ++i)
    ASSERT_TRUE(exact.Add("s/" + std::to_string(i), centers[i % 30] + Eigen::VectorXf::Constant(dim, 0.01f * i)).ok());
  ASSERT_TRUE(exact.Remove("s/3").ok());
  const auto e1 = exact.Search(probe, 10), e2 = exact.SearchExact(probe, 10);
  ASSERT_EQ(e1.size(), 10u);
  for (size_t i = 0; i < e1.size(); ++i) EXPECT_EQ(e1[i].label, e2[i].label);
  ASSERT_TRUE(exact.Save(dir.file("exact")).ok());
  EXPECT_FALSE(std::filesystem::exists(dir.file("exact") + ".hnsw"));
  auto exact_back = DescriptorIndex::Load(dir.file("exact"), exact_only);
  ASSERT_TRUE(exact_back.ok()) << exact_back.error();
  EXPECT_EQ(exact_back->size(), 499u);
  const auto e3 = exact_back->Search(probe, 10);
  ASSERT_EQ(e3.size(), 10u);
  for (size_t i = 0; i < e3.size(); ++i) EXPECT_EQ(exact_back->id(e3[i].label), exact.id(e1[i].label));
  EXPECT_GT(exact.MemoryBytes(), 0u);
}

TEST(KittiLoopPair, MatchedWithRelativePoseOfTheReference) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  const PointCloud& map_scan = Kitti("000720.bin");
  const PointCloud& query_scan = Kitti("001500.bin");
  double ref_fit = 0;
  const Pose reference = ReferenceIcp(query_scan, map_scan, &ref_fit);
  // The documented geometry of the pair: ~2.6 m apart, ~149 deg of yaw.
  EXPECT_NEAR(reference.translation().head<2>().norm(), 2.6, 0.5);
  EXPECT_NEAR(std::abs(WrapDeg(Yaw(reference) * 180 / M_PI)), 149, 4);
  EXPECT_GT(ref_fit, 0.4);

  // The map: the scan as a submap with its frame as the origin, and decoys
  // that share its statistics but are other places (the same scan far away
  // would be an exact duplicate): the scan mirrored, and the scan seen from
  // 19 m away (shifted in its frame, cropped again). Retrieval must pick the
  // real one out of three.
  test::ScanPlaceMap m;
  m.clouds["kitti/000720"] = map_scan;
  PointCloud mirror = map_scan, shifted;
  for (auto& p : mirror.xyz) p.y() = -p.y();
  m.clouds["kitti/mirror"] = mirror;
  for (size_t i = 0; i < map_scan.size(); ++i) {
    const Eigen::Vector3f p = map_scan.xyz[i] + Eigen::Vector3f(18.f, 6.f, 0.f);
    if (p.head<2>().norm() < 80.f) shifted.push_back(p, map_scan.intensity[i]);
  }
  m.clouds["kitti/shifted"] = shifted;
  ASSERT_NO_FATAL_FAILURE(m.Build());
  const PlaceMap& map = *m.map;

  PlaceQuery q;
  q.scan = query_scan;
  LocalizerConfig lc;
  lc.rerank = RerankMode::kAlways;
  auto r = Localize(map, q, lc);
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_GE(r->candidates.size(), 2u) << "the decoys are candidates too";
  EXPECT_EQ(r->candidates[0].submap_id, "kitti/000720");
  EXPECT_NEAR(std::abs(WrapDeg(r->candidates[0].yaw_rad * 180 / M_PI)), 149, 12) << "Scan Context yaw";
  ASSERT_TRUE(r->prior.valid) << r->prior.reason;
  EXPECT_TRUE(r->prior.reliable) << r->prior.reason;
  const double dt = (r->prior.pose.translation() - reference.translation()).norm();
  const double dr = RotationAngle(r->prior.pose, reference) * 180 / M_PI;
  EXPECT_LT(dt, 0.3) << "pose prior vs reference, metres";
  EXPECT_LT(dr, 2.0) << "pose prior vs reference, degrees";
  std::printf(
      "KITTI loop pair: reference |t| %.2f m yaw %.1f deg; prior off by %.3f m %.3f deg; fitness %.2f, %d inliers, SC "
      "distance %.3f\n",
      reference.translation().head<2>().norm(), WrapDeg(Yaw(reference) * 180 / M_PI), dt, dr, r->prior.fitness,
      r->prior.inliers, r->candidates[0].descriptor_distance);
}

}  // namespace
}  // namespace cairn

namespace {
// A submap's keyframe bags travel as back-to-back vectors; a truncated blob is an error.
TEST(ImageBags, SeveralVectorsRoundTripAndTruncationFails) {
  cairn::DescriptorVector a{Eigen::VectorXf::Constant(5, 0.5f), 7}, b{Eigen::VectorXf::Constant(5, -1.f), 7};
  const std::string blob = cairn::SerializeDescriptorVector(a) + cairn::SerializeDescriptorVector(b);
  auto v = cairn::DeserializeDescriptorVectors(blob);
  ASSERT_TRUE(v.ok()) << v.error();
  ASSERT_EQ(v->size(), 2u);
  EXPECT_EQ((*v)[1].v, b.v);
  EXPECT_FALSE(cairn::DeserializeDescriptorVectors(blob.substr(0, blob.size() - 3)).ok());
  EXPECT_EQ(cairn::SubmapOfImageBag(cairn::ImageBagId("s/000001", 1)), "s/000001");
}
}  // namespace

namespace cairn {
namespace {

SparseVector RandomBag(std::mt19937& rng, int dim, int words) {
  std::uniform_int_distribution<int> w(0, dim - 1);
  std::uniform_real_distribution<float> u(0.1f, 1.f);
  std::map<uint32_t, float> m;
  for (int i = 0; i < words; ++i) m[static_cast<uint32_t>(w(rng))] += u(rng);
  SparseVector v;
  float n2 = 0;
  for (const auto& [k, x] : m) v.index.push_back(k), v.value.push_back(x), n2 += x * x;
  for (float& x : v.value) x /= std::sqrt(n2);
  return v;
}

// The inverted file ranks as an exact dense search of the same unit
// vectors: distance 2 - 2 cos, ties and vectors sharing no word included.
TEST(InvertedIndex, RanksAsAnExactDenseSearch) {
  std::mt19937 rng(5);
  constexpr int dim = 2000;
  InvertedIndex index(dim);
  std::vector<Eigen::VectorXf> dense;
  for (int i = 0; i < 300; ++i) {
    const SparseVector v = RandomBag(rng, dim, 40);
    ASSERT_TRUE(index.Add("bag" + std::to_string(i), v).ok());
    Eigen::VectorXf d = Eigen::VectorXf::Zero(dim);
    for (size_t j = 0; j < v.size(); ++j) d[v.index[j]] = v.value[j];
    dense.push_back(d);
  }
  for (int q = 0; q < 20; ++q) {
    const SparseVector qv = RandomBag(rng, dim, 40);
    Eigen::VectorXf qd = Eigen::VectorXf::Zero(dim);
    for (size_t j = 0; j < qv.size(); ++j) qd[qv.index[j]] = qv.value[j];
    std::vector<std::pair<float, uint32_t>> ref;
    for (uint32_t l = 0; l < dense.size(); ++l) ref.emplace_back((dense[l] - qd).squaredNorm(), l);
    std::stable_sort(ref.begin(), ref.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    const auto hits = index.Search(qv, 300);
    ASSERT_EQ(hits.size(), 300u) << "every bag, those sharing no word last";
    for (size_t i = 0; i < 30; ++i) {
      EXPECT_NEAR(hits[i].distance, ref[i].first, 1e-4);
      if (std::abs(ref[i].first - ref[i + 1].first) > 1e-4 && (i == 0 || std::abs(ref[i].first - ref[i - 1].first) > 1e-4)) {
        EXPECT_EQ(hits[i].label, ref[i].second) << "rank " << i;
      }
    }
    EXPECT_FLOAT_EQ(hits.back().distance, 2.f);
    // Restricted to some labels: the same order among them.
    const std::vector<uint32_t> among = {ref[5].second, ref[1].second, ref[200].second};
    const auto some = index.SearchAmong(qv, 10, among);
    ASSERT_EQ(some.size(), 3u);
    EXPECT_EQ(some[0].label, ref[1].second);
    EXPECT_EQ(some[1].label, ref[5].second);
    EXPECT_EQ(some[2].label, ref[200].second);
  }
  // An id is added once: a second vector under it is refused, the first kept.
  EXPECT_FALSE(index.Add("bag7", RandomBag(rng, dim, 40)).ok());
  EXPECT_EQ(index.size(), 300u);
  SparseVector first;
  for (int w = 0; w < dim; ++w)
    if (dense[7][w] != 0.f) first.index.push_back(static_cast<uint32_t>(w)), first.value.push_back(dense[7][w]);
  const auto own = index.Search(first, 1);
  ASSERT_EQ(own.size(), 1u);
  EXPECT_EQ(index.id(own[0].label), "bag7");
  EXPECT_NEAR(own[0].distance, 0.f, 1e-5);
  // What else it refuses: indices past its dimensions, unsorted indices.
  SparseVector bad;
  bad.index = {3, dim};
  bad.value = {0.6f, 0.8f};
  EXPECT_FALSE(index.Add("bad", bad).ok());
  bad.index = {5, 3};
  EXPECT_FALSE(index.Add("bad", bad).ok());
  EXPECT_EQ(index.label("bad"), -1);
}

TEST(InvertedIndex, SparseVectorBlobRoundTrip) {
  std::mt19937 rng(6);
  std::vector<SparseVector> bags = {RandomBag(rng, 16384, 900), RandomBag(rng, 16384, 1200), SparseVector{}};
  auto blob = SerializeSparseVectors(bags, 0xabcd1234u);
  ASSERT_TRUE(blob.ok()) << blob.error();
  EXPECT_LT(blob->size(), 12u + 4u * 3 + 4u * (bags[0].size() + bags[1].size()) + 1) << "4 bytes a word";
  auto back = DeserializeSparseVectors(*blob);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back->fingerprint, 0xabcd1234u);
  ASSERT_EQ(back->vectors.size(), bags.size());
  for (size_t b = 0; b < bags.size(); ++b) {
    ASSERT_EQ(back->vectors[b].index, bags[b].index);
    for (size_t i = 0; i < bags[b].size(); ++i) EXPECT_NEAR(back->vectors[b].value[i], bags[b].value[i], 2e-5);
  }
  EXPECT_FALSE(DeserializeSparseVectors(blob->substr(0, blob->size() - 2)).ok()) << "truncated";
  EXPECT_FALSE(DeserializeSparseVectors("SPV0" + blob->substr(4)).ok()) << "magic";
  SparseVector wide;
  wide.index = {70000};
  wide.value = {1.f};
  EXPECT_FALSE(SerializeSparseVectors({wide}, 1).ok()) << "16-bit word ids";
}

}  // namespace
}  // namespace cairn

namespace cairn {
namespace {

// A map stored before bags were sparse (dense GDV1 vectors, one per
// keyframe) loads them under its own vocabulary; under another one the
// bag is computed again from the anchored features.
TEST(InvertedIndex, AMapStoredWithDenseBagsLoadsThem) {
  std::mt19937_64 rng(3);
  auto vocabulary = std::make_shared<Vocabulary>();
  for (int w = 0; w < 8; ++w) vocabulary->words.push_back({rng(), rng(), rng(), rng()});
  vocabulary->idf.assign(8, 1.f);
  vocabulary->fingerprint = 77;
  PlaceConfig pc;
  pc.vocabulary = vocabulary;
  std::mt19937 prng(4);
  std::uniform_real_distribution<float> u(-20.f, 20.f);
  PointCloud cloud;
  for (int i = 0; i < 3000; ++i) cloud.push_back({u(prng), u(prng), 0.1f * std::abs(u(prng))}, 0.f);
  AnchoredFeatures anchored;
  for (int w : {2, 5, 5}) anchored.points.emplace_back(1.f, 2.f, 3.f), anchored.descriptors.push_back(vocabulary->words[w]);
  Eigen::VectorXf front = Eigen::VectorXf::Zero(8), rear = Eigen::VectorXf::Zero(8);
  front[2] = 0.6f, front[5] = 0.8f, rear[1] = 1.f;
  const std::string dense = SerializeDescriptorVector({front, 77}) + SerializeDescriptorVector({rear, 77});
  LocalFeatures features;
  features.keypoints = {Eigen::Vector3f(1.f, 0.f, 0.f)};
  features.features = Eigen::MatrixXf::Constant(1, 33, 1.f / std::sqrt(33.f));
  auto add = [&](PlaceMap& map, const std::string& bags) {
    Submap meta;
    meta.id = "s";
    meta.session_id = "a";
    return map.Add(meta,
                   {{kScanContextKind, SerializeScanContext(ComputeScanContext(cloud), 80.f)}, {kImageBowKind, bags}},
                   {{pc.local_features, SerializeLocalFeatures(features)}, {kImageFeaturesKind, SerializeAnchoredFeatures(anchored)}});
  };
  PlaceMap own(pc);
  const Status added = add(own, dense);
  ASSERT_TRUE(added.ok()) << added.error();
  ASSERT_EQ(own.image_index().size(), 2u);
  const SparseVector q{{2, 5}, {0.6f, 0.8f}};
  auto hits = own.image_index().Search(q, 2);
  ASSERT_EQ(hits.size(), 2u);
  EXPECT_EQ(own.image_index().id(hits[0].label), ImageBagId("s", 0));
  EXPECT_NEAR(hits[0].distance, 0.f, 1e-6);
  EXPECT_NEAR(hits[1].distance, 2.f, 1e-6);

  vocabulary->fingerprint = 78;  // another vocabulary: one bag of the anchored words
  PlaceMap other(pc);
  ASSERT_TRUE(add(other, dense).ok());
  ASSERT_EQ(other.image_index().size(), 1u);
  hits = other.image_index().Search(BagOfWords(*vocabulary, anchored.descriptors), 1);
  ASSERT_EQ(hits.size(), 1u);
  EXPECT_NEAR(hits[0].distance, 0.f, 1e-6);
}

// Small synthetic submaps with one keyframe feature each (a word of an
// 8-word vocabulary) and 4-d learned keyframe descriptors (weights
// fingerprint 5); queries with one image without features, so that what
// LocalizeImages returns is the retrieval alone, nothing for PnP to verify.
struct KeyframeMaps {
  std::shared_ptr<Vocabulary> vocabulary = std::make_shared<Vocabulary>();
  PlaceConfig config;
  PointCloud cloud;
  LocalFeatures features;

  KeyframeMaps() {
    std::mt19937_64 rng(3);
    for (int w = 0; w < 8; ++w) vocabulary->words.push_back({rng(), rng(), rng(), rng()});
    vocabulary->idf.assign(8, 1.f);
    vocabulary->fingerprint = 77;
    auto model = std::make_shared<ImageDescriptorModel>();
    model->networks.resize(1);
    model->networks[0].fc_b = Eigen::VectorXf::Zero(4);
    model->fingerprint = 5;
    config.vocabulary = vocabulary;
    config.image_model = model;
    std::mt19937 prng(4);
    std::uniform_real_distribution<float> u(-20.f, 20.f);
    for (int i = 0; i < 3000; ++i) cloud.push_back({u(prng), u(prng), 0.1f * std::abs(u(prng))}, 0.f);
    features.keypoints = {Eigen::Vector3f(1.f, 0.f, 0.f)};
    features.features = Eigen::MatrixXf::Constant(1, 33, 1.f / std::sqrt(33.f));
  }
  // globals: the kImageGlobalKind blob (empty: none); the origin at (x, 0).
  Status Add(PlaceMap& map, const std::string& id, int word, const std::string& globals, double x = 0) const {
    AnchoredFeatures anchored;
    anchored.points.emplace_back(1.f, 2.f, 3.f);
    anchored.descriptors.push_back(vocabulary->words[word]);
    Submap meta;
    meta.id = id;
    meta.session_id = "a";
    meta.origin.translation() = Eigen::Vector3d(x, 0, 0);
    std::map<std::string, std::string> d{{kScanContextKind, SerializeScanContext(ComputeScanContext(cloud), 80.f)}};
    if (!globals.empty()) d[kImageGlobalKind] = globals;
    return map.Add(meta, d,
                   {{config.local_features, SerializeLocalFeatures(features)},
                    {kImageFeaturesKind, SerializeAnchoredFeatures(anchored)}});
  }
  ImageQueryFeatures Query(int word, const Eigen::Vector4f& global) const {
    ImageQueryFeatures q;
    q.images.resize(1);
    PinholeCamera camera;
    camera.width = 640, camera.height = 480, camera.fx = camera.fy = 500, camera.cx = 320, camera.cy = 240;
    q.cameras = {camera};
    q.lifted.resize(1);
    q.lifted_from_depth = {false};
    q.bow = BagOfWords(*vocabulary, {vocabulary->words[word]});
    q.global = {global};
    return q;
  }
};

std::string Globals(const std::vector<Eigen::Vector4f>& keyframes, uint32_t fingerprint) {
  std::string blob;
  for (const auto& g : keyframes) blob += SerializeDescriptorVector({g, fingerprint});
  return blob;
}

// Learned keyframe descriptors load under the weights that made them (one
// index entry per keyframe) and are counted stale under other weights.
TEST(ImageGlobalIndex, KeyframeDescriptorsLoadUnderTheirWeights) {
  const KeyframeMaps k;
  const Eigen::Vector4f front(1.f, 0.f, 0.f, 0.f), rear(0.f, 1.f, 0.f, 0.f);
  PlaceMap map(k.config);
  ASSERT_TRUE(k.Add(map, "s", 0, Globals({front, rear}, 5)).ok());
  ASSERT_TRUE(k.Add(map, "t", 1, Globals({front, rear}, 6)).ok());  // other weights
  EXPECT_EQ(map.image_global_index().size(), 2u);
  EXPECT_EQ(map.submap(0).image_globals, 2);
  EXPECT_EQ(map.submap(1).image_globals, 0);
  EXPECT_EQ(map.stale_image_global(), 1u);
  auto hits = map.image_global_index().SearchExact(Eigen::Vector4f(0.f, 1.f, 0.f, 0.f), 1);
  ASSERT_EQ(hits.size(), 1u);
  EXPECT_EQ(map.image_global_index().id(hits[0].label), ImageBagId("s", 1));
  const auto kinds = map.descriptor_kinds();
  EXPECT_NE(std::find(kinds.begin(), kinds.end(), kImageGlobalKind), kinds.end());
  // A damaged blob is an error naming the submap, not a silent skip.
  const Status bad = k.Add(map, "u", 2, "GDV1xx");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("'u'"), std::string::npos) << bad.error();
}

// A submap whose keyframes lack learned descriptors is still retrieved, by
// its bag: on such a map the learned ranking is fused with the bags'.
TEST(ImageGlobalIndex, KeyframesWithoutLearnedDescriptorsAreStillRetrieved) {
  const KeyframeMaps k;
  const Eigen::Vector4f g(1.f, 0.f, 0.f, 0.f);
  const ImageQueryFeatures q = k.Query(3, g);
  auto ids = [&](const PlaceMap& map) {
    auto r = LocalizeImages(map, q, {}, {});  // the default: the learned ranking
    EXPECT_TRUE(r.ok()) << r.error();
    std::set<std::string> out;
    if (r.ok())
      for (const auto& c : r->candidates) out.insert(c.submap_id);
    return out;
  };
  PlaceMap complete(k.config);
  ASSERT_TRUE(k.Add(complete, "s", 1, Globals({g}, 5)).ok());
  ASSERT_TRUE(k.Add(complete, "t", 3, Globals({g}, 5)).ok());
  EXPECT_EQ(ids(complete), (std::set<std::string>{"s", "t"}));
  PlaceMap partial(k.config);
  ASSERT_TRUE(k.Add(partial, "s", 1, Globals({g}, 5)).ok());
  ASSERT_TRUE(k.Add(partial, "t", 3, "").ok());
  EXPECT_EQ(partial.stale_image_global(), 1u);
  EXPECT_EQ(ids(partial), (std::set<std::string>{"s", "t"}));  // the learned index alone holds only s
}

// An approximate position restricts the learned search to the keyframes
// of the submaps around it, as it does the bags'.
TEST(ImageGlobalIndex, AnApproximatePositionRestrictsTheLearnedSearch) {
  const KeyframeMaps k;
  PlaceMap map(k.config);
  for (int i = 0; i < 3; ++i)  // at x = 0, 100, 200 m; the learned descriptor favours the first
    ASSERT_TRUE(k.Add(map, "m" + std::to_string(i), i,
                      Globals({Eigen::Vector4f(1.f, 0.3f * i, 0.f, 0.f).normalized()}, 5), 100.0 * i)
                    .ok());
  const ImageQueryFeatures q = k.Query(0, Eigen::Vector4f(1.f, 0.f, 0.f, 0.f));
  QueryOptions options;
  auto r = LocalizeImages(map, q, options, {});
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_EQ(r->candidates.size(), 3u);
  EXPECT_EQ(r->candidates[0].submap_id, "m0");
  options.approx_position = Eigen::Vector2d(190.0, 5.0);
  options.approx_radius_m = 30.0;
  r = LocalizeImages(map, q, options, {});
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_EQ(r->candidates.size(), 1u);
  EXPECT_EQ(r->candidates[0].submap_id, "m2");
}

}  // namespace
}  // namespace cairn

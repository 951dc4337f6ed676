// Pose priors that say when they are wrong: registration against the wrong
// place, from a wrong yaw, on scans that break their platform's
// assumptions, and streams whose answers jump; and the fast local features
// they are verified with. Real KITTI scans (../shared/data).
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <numeric>

#include "kitti_place.h"
#include "localize/localizer.h"
#include "localize/stream_check.h"
#include "registration/umeyama.h"
#include "rerank/spectral.h"

namespace cairn {
namespace {

using test::Kitti;
using test::Transform;

Pose MakePose(double yaw, const Eigen::Vector3d& t = Eigen::Vector3d::Zero(), double roll = 0) {
  Pose p = Pose::Identity();
  p.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  p.translation() = t;
  return p;
}

double AngleDeg(const Pose& a, const Pose& b) { return RotationAngle(a, b) * 180 / M_PI; }

TEST(SparseFpfh, RecoversAKnownTransformOnARealScan) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  const PointCloud& scan = Kitti("000720.bin");
  const Pose truth = MakePose(0.7, Eigen::Vector3d(3.0, -1.5, 0.2));
  PlaceConfig pc;
  const GicpCloud a = PrepareGicpCloud(scan, pc.gicp);
  const GicpCloud b = PrepareGicpCloud(Transform(scan, truth), pc.gicp);
  auto fa = ComputeSparseFpfh(a, pc.fpfh), fb = ComputeSparseFpfh(b, pc.fpfh);
  ASSERT_TRUE(fa.ok() && fb.ok());
  ASSERT_GT(fa->size(), 60u);
  EXPECT_EQ(fa->features.cols(), 33);
  for (Eigen::Index i = 0; i < fa->features.rows(); ++i) EXPECT_NEAR(fa->features.row(i).norm(), 1.f, 1e-4f);
  // b's features matched back to a's: the consistent set gives the transform a -> b.
  const Verification v = VerifySpectral(*fa, *fb);
  ASSERT_GE(v.inliers.size(), 8u) << "score " << v.score;
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<double> w;
  for (int i : v.inliers) {
    src.push_back(fa->keypoints[v.correspondences[i].query].cast<double>());
    dst.push_back(fb->keypoints[v.correspondences[i].candidate].cast<double>());
    w.push_back(1.0);
  }
  auto t = WeightedUmeyama(src, dst, w);
  ASSERT_TRUE(t.ok());
  EXPECT_LT((t->translation() - truth.translation()).norm(), 1.0);
  EXPECT_LT(AngleDeg(*t, truth), 5.0);
}

// Each pair of two points is computed once and counted for both: right
// only if that gives what each point's own pass gives, whatever the order
// the points come in.
TEST(SparseFpfh, FeaturesDoNotDependOnPointOrder) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  PlaceConfig pc;
  const GicpCloud a = PrepareGicpCloud(Kitti("000720.bin"), pc.gicp);
  std::vector<size_t> order(a.points.size());
  std::iota(order.begin(), order.end(), 0);
  std::reverse(order.begin(), order.end());
  std::swap(order[0], order[order.size() / 2]);
  GicpCloud b;
  for (size_t i : order) {
    b.points.push_back(a.points[i]);
    b.normals.push_back(a.normals[i]);
    b.covariances.push_back(a.covariances[i]);
  }
  b.tree = std::make_unique<KdTree3>(b.points);
  auto fa = ComputeSparseFpfh(a, pc.fpfh), fb = ComputeSparseFpfh(b, pc.fpfh);
  ASSERT_TRUE(fa.ok() && fb.ok());
  ASSERT_GT(fa->size(), 60u);
  ASSERT_EQ(fa->size(), fb->size());
  for (size_t k = 0; k < fa->size(); ++k) {
    ASSERT_EQ(fa->keypoints[k], fb->keypoints[k]) << "keypoint " << k;
    EXPECT_LT((fa->features.row(static_cast<Eigen::Index>(k)) - fb->features.row(static_cast<Eigen::Index>(k)))
                  .cwiseAbs()
                  .maxCoeff(),
              1e-5f)
        << "keypoint " << k;
  }
}

// The one-pass preparation takes the k nearest neighbours from the radius
// searches of the features: the same cloud, normals and features as
// PrepareGicpCloud then ComputeSparseFpfh, on both KITTI scans.
TEST(SparseFpfh, OnePassEqualsPreparingThenDescribing) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  PlaceConfig pc;
  for (const char* name : {"000720.bin", "001500.bin"}) {
    const PointCloud& scan = Kitti(name);
    const GicpCloud a = PrepareGicpCloud(scan, pc.gicp);
    auto fa = ComputeSparseFpfh(a, pc.fpfh);
    auto b = ComputeSurfaceAndSparseFpfh(scan, pc.gicp, pc.fpfh);
    ASSERT_TRUE(fa.ok() && b.ok());
    ASSERT_EQ(a.points, b->surface.points) << name;
    size_t differ = 0;
    for (size_t i = 0; i < a.points.size(); ++i)
      differ += (a.normals[i] - b->surface.normals[i]).norm() > 1e-5f ||
                (a.covariances[i] - b->surface.covariances[i]).cwiseAbs().maxCoeff() > 1e-5f;
    EXPECT_EQ(differ, 0u) << name << ": normals that differ";
    ASSERT_GT(fa->size(), 60u);
    ASSERT_EQ(fa->size(), b->features.size()) << name;
    EXPECT_EQ(fa->keypoints, b->features.keypoints) << name;
    EXPECT_LT((fa->features - b->features.features).cwiseAbs().maxCoeff(), 1e-5f) << name;
    // And the search the registration runs finds the same points.
    uint32_t ia = 0, ib = 0;
    float da = 0, db = 0;
    ASSERT_TRUE(a.tree->NearestWithin(scan.xyz[100], 4.f, &ia, &da));
    ASSERT_TRUE(b->surface.tree->NearestWithin(scan.xyz[100], 4.f, &ib, &db));
    EXPECT_EQ(ia, ib);
  }
}

TEST(SparseFpfh, MapOfTheOtherRecipeGetsItsFeaturesFromGeometry) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  PlaceConfig legacy;
  legacy.local_features = kFpfhKind;
  const PointCloud& scan = Kitti("000720.bin");
  auto d = ComputeSubmapDescriptors(scan, legacy);
  ASSERT_TRUE(d.ok());
  ASSERT_TRUE(d->local_features.count(kFpfhKind));
  ASSERT_FALSE(d->local_features.count(kFpfhSparseKind));
  Submap meta;
  meta.id = "s";
  PlaceMap without_loader{PlaceConfig{}};
  const Status refused = without_loader.Add(meta, d->descriptors, d->local_features);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().find("re-ingest"), std::string::npos) << refused.error();
  PlaceMap map(PlaceConfig{}, [&](const std::string&) -> Result<PointCloud> { return scan; });
  ASSERT_TRUE(map.Add(meta, d->descriptors, d->local_features).ok());
  EXPECT_EQ(map.recomputed_features(), 1u);
  EXPECT_GT(map.submap(0).features.size(), 30u);
}

TEST(PoseHonesty, WrongPlaceSubmapGivesAnUnreliablePrior) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  // The map holds only other places: the scan mirrored (same statistics, no
  // rigid transform fits it) and another street, the pair's second scan
  // moved 60 m off so that it is not the query's place.
  test::ScanPlaceMap m;
  PointCloud mirror = Kitti("000720.bin");
  for (auto& p : mirror.xyz) p.y() = -p.y();
  m.clouds["mirror"] = mirror;
  ASSERT_NO_FATAL_FAILURE(m.Build());
  PlaceQuery q;
  q.scan = Kitti("001500.bin");
  LocalizerConfig lc;
  lc.rerank = RerankMode::kAlways;
  auto r = Localize(*m.map, q, lc);
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_EQ(r->candidates[0].submap_id, "mirror");
  EXPECT_FALSE(r->prior.reliable) << "a prior against a wrong place must not be trusted; fitness "
                                  << r->prior.fitness;
  EXPECT_FALSE(r->prior.reason.empty());
  std::printf("wrong place: fitness %.2f, reason: %s\n", r->prior.fitness, r->prior.reason.c_str());
}

TEST(PoseHonesty, WrongYawSeedConvergesToTheReferenceOrIsFlagged) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  test::ScanPlaceMap m;
  m.clouds["kitti/000720"] = Kitti("000720.bin");
  ASSERT_NO_FATAL_FAILURE(m.Build());
  double reference_fitness = 0;
  const Pose reference = test::ReferenceIcp(Kitti("001500.bin"), Kitti("000720.bin"), &reference_fitness);
  auto qf = ComputeQueryFeatures(Kitti("001500.bin"), m.pc);
  ASSERT_TRUE(qf.ok()) << qf.error();
  const double ref_yaw = Yaw(reference);
  for (int hypotheses : {1, 4}) {
    for (double off_deg : {0.0, 40.0, 90.0, 180.0, -120.0}) {
      Candidate c;
      c.label = 0;
      c.submap_id = "kitti/000720";
      c.yaw_rad = ref_yaw + off_deg * M_PI / 180;
      LocalizerConfig lc;
      lc.pose.yaw_hypotheses = hypotheses;
      const PosePrior p = EstimatePosePrior(*m.map, *qf, {c}, Verification{}, QueryOptions{}, lc);
      ASSERT_TRUE(p.valid) << p.reason;
      const double dt = (p.pose.translation() - reference.translation()).norm();
      const double dr = AngleDeg(p.pose, reference);
      const bool converged = dt < 0.5 && dr < 2.0;
      EXPECT_TRUE(converged || !p.reliable)
          << "seed " << off_deg << " deg, " << hypotheses << " hypotheses: off by " << dt << " m " << dr
          << " deg and flagged reliable";
      if (off_deg == 0.0) {
        EXPECT_TRUE(converged && p.reliable) << p.reason << " " << dt << " m " << dr << " deg";
      }
      // With the turned starts, a 90-degree-wrong seed still reaches the reference.
      if (hypotheses == 4 && off_deg == 90.0) {
        EXPECT_TRUE(converged) << dt << " m " << dr << " deg";
      }
      std::printf("seed %+6.0f deg, %d hypotheses: off %.2f m %.1f deg, fitness %.2f, %s %s\n", off_deg, hypotheses,
                  dt, dr, p.fitness, p.reliable ? "reliable" : "unreliable:", p.reason.c_str());
    }
  }
}

TEST(PoseHonesty, ScansThatBreakTheirPlatformAreUnreliable) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  test::ScanPlaceMap m;
  m.clouds["kitti/000720"] = Kitti("000720.bin");
  ASSERT_NO_FATAL_FAILURE(m.Build());
  // Tilted 25 degrees: a car's mount is level, a hand-held sensor's is not.
  PlaceQuery tilted;
  tilted.scan = Transform(Kitti("001500.bin"), MakePose(0, Eigen::Vector3d::Zero(), 25 * M_PI / 180));
  auto car = Localize(*m.map, tilted);
  ASSERT_TRUE(car.ok()) << car.error();
  EXPECT_FALSE(car->prior.reliable);
  EXPECT_NE(car->prior.reason.find("ground"), std::string::npos) << car->prior.reason;
  tilted.options.platform = PlatformPreset("handheld").value();
  auto handheld = Localize(*m.map, tilted);
  ASSERT_TRUE(handheld.ok()) << handheld.error();
  EXPECT_EQ(handheld->prior.reason.find("ground"), std::string::npos) << handheld->prior.reason;
  // The ground gone (returns more than 0.5 m below the sensor removed): the
  // lowest returns left are not where a car's ground is.
  PlaceQuery walls;
  for (size_t i = 0; i < Kitti("001500.bin").size(); ++i)
    if (Kitti("001500.bin").xyz[i].z() > -0.5f) walls.scan.push_back(Kitti("001500.bin").xyz[i], 0.f);
  auto r = Localize(*m.map, walls);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_FALSE(r->prior.reliable);
  EXPECT_NE(r->prior.reason.find("ground"), std::string::npos) << r->prior.reason;
  std::printf("no ground: %s\n", r->prior.reason.c_str());
  EXPECT_FALSE(PlatformPreset("submarine").ok());
}

PosePrior Prior(double x, double y, double yaw_deg = 0) {
  PosePrior p;
  p.valid = p.reliable = true;
  p.pose = MakePose(yaw_deg * M_PI / 180, Eigen::Vector3d(x, y, 0));
  p.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 0.01;
  return p;
}

TEST(StreamCheck, FlagsAJumpAndCountsAgreement) {
  const PlatformProfile car = PlatformPreset("car").value();
  StreamTrack s;
  const int64_t second = 1'000'000'000;
  PosePrior p = Prior(0, 0);
  EXPECT_FALSE(CheckStream(&s, 1 * second, car, &p).checked);
  p = Prior(10, 0);  // 10 m in 1 s: fine for a car
  auto v = CheckStream(&s, 2 * second, car, &p);
  EXPECT_TRUE(v.checked && v.consistent);
  EXPECT_EQ(v.agreeing, 2);
  EXPECT_TRUE(p.reliable);
  p = Prior(400, 0);  // 390 m in 1 s: not a car
  v = CheckStream(&s, 3 * second, car, &p);
  EXPECT_TRUE(v.checked);
  EXPECT_FALSE(v.consistent);
  EXPECT_FALSE(p.reliable);
  EXPECT_EQ(p.reason.rfind("inconsistent_with_stream", 0), 0u) << p.reason;
  p = Prior(20, 0, 170);  // back on the track but turned around in 1 s (from the last trusted answer, 2 s)
  v = CheckStream(&s, 4 * second, car, &p);
  EXPECT_FALSE(p.reliable) << "170 degrees in 2 s";
  p = Prior(30, 0);
  v = CheckStream(&s, 5 * second, car, &p);
  EXPECT_TRUE(v.consistent);
  EXPECT_EQ(v.agreeing, 3);
  // An unreliable prior is neither checked nor counted.
  PosePrior bad = Prior(0, 0);
  bad.reliable = false;
  EXPECT_FALSE(CheckStream(&s, 6 * second, car, &bad).checked);
  // The same 10 m in 1 s is too fast for a hand-held sensor.
  StreamTrack walk;
  const PlatformProfile handheld = PlatformPreset("handheld").value();
  p = Prior(0, 0);
  CheckStream(&walk, 1 * second, handheld, &p);
  p = Prior(10, 0);
  EXPECT_FALSE(CheckStream(&walk, 2 * second, handheld, &p).consistent);
  EXPECT_FALSE(p.reliable);
}

TEST(StreamCheck, AgreeingContradictionsReplaceAWrongTrack) {
  const PlatformProfile car = PlatformPreset("car").value();
  StreamTrack s;
  const int64_t second = 1'000'000'000;
  PosePrior p = Prior(1000, 0);  // a wrong first answer
  CheckStream(&s, 1 * second, car, &p);
  // Then the true track, 1 km away, three times in a row.
  for (int k = 0; k < 3; ++k) {
    p = Prior(5.0 * k, 0);
    const auto v = CheckStream(&s, (2 + k) * second, car, &p);
    if (k < 2) {
      EXPECT_FALSE(p.reliable) << k;
    } else {
      EXPECT_TRUE(p.reliable) << "the third agreeing answer takes the track over";
      EXPECT_TRUE(v.consistent);
      EXPECT_EQ(v.agreeing, 3);
    }
  }
  // Without times nothing is checked.
  StreamTrack untimed;
  p = Prior(0, 0);
  CheckStream(&untimed, 0, car, &p);
  p = Prior(5000, 0);
  EXPECT_FALSE(CheckStream(&untimed, 0, car, &p).checked);
  EXPECT_TRUE(p.reliable);
}

}  // namespace
}  // namespace cairn

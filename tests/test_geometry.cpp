#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "geometry/cloud_distance.h"
#include "geometry/pose.h"
#include "geometry/voxel.h"
#include "map/types.h"

namespace cairn {
namespace {

Pose RandomPose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  const Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
  return PoseFromQuaternion(q.normalized(), Eigen::Vector3d(100 * u(rng), 100 * u(rng), 10 * u(rng)));
}

TEST(Pose, QuaternionMatrixKittiRoundTrip) {
  std::mt19937 rng(1);
  for (int i = 0; i < 50; ++i) {
    const Pose p = RandomPose(rng);
    auto from_matrix = PoseFromMatrix(p.matrix());
    ASSERT_TRUE(from_matrix.ok()) << from_matrix.error();
    EXPECT_LT((from_matrix->matrix() - p.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    auto from_row = PoseFromKittiRow(PoseToKittiRow(p));
    ASSERT_TRUE(from_row.ok());
    EXPECT_LT((from_row->matrix() - p.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::Quaterniond q(p.linear());
    const Pose back = PoseFromQuaternion(q, p.translation());
    EXPECT_LT((back.matrix() - p.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Pose, KittiTextRoundTripKeepsPrecision) {
  std::mt19937 rng(2);
  const Pose p = RandomPose(rng);
  std::array<double, 12> row{};
  std::istringstream in(FormatKittiRow(p));
  for (double& v : row) in >> v;
  auto back = PoseFromKittiRow(row);
  ASSERT_TRUE(back.ok());
  EXPECT_LT((back->matrix() - p.matrix()).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(Pose, RejectsNonRotations) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(0, 0) = 2.0;
  auto r = PoseFromMatrix(m);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("not a proper rotation"), std::string::npos);
  m = Eigen::Matrix4d::Identity();
  m(0, 0) = -1;  // reflection
  EXPECT_FALSE(PoseFromMatrix(m).ok());
  m = Eigen::Matrix4d::Identity();
  m(1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(PoseFromMatrix(m).ok());
}

TEST(Pose, TumLineHasQuaternionXyzw) {
  const Pose p = PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                                    Eigen::Vector3d(1, 2, 3));
  std::istringstream in(FormatTumLine(12.5, p));
  double t, x, y, z, qx, qy, qz, qw;
  in >> t >> x >> y >> z >> qx >> qy >> qz >> qw;
  EXPECT_DOUBLE_EQ(t, 12.5);
  EXPECT_NEAR(qz, std::sqrt(0.5), 1e-8);
  EXPECT_NEAR(qw, std::sqrt(0.5), 1e-8);
  EXPECT_NEAR(Yaw(p), M_PI / 2, 1e-12);
}

TEST(Voxel, CentroidsDeterministicAndOrderIndependent) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-10, 10);
  PointCloud cloud;
  for (int i = 0; i < 20000; ++i) cloud.push_back({u(rng), u(rng), u(rng) * 0.1f}, u(rng));
  const PointCloud a = VoxelDownsample(cloud, 0.5f);
  PointCloud shuffled = cloud;
  std::vector<size_t> order(cloud.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  for (size_t i = 0; i < order.size(); ++i) {
    shuffled.xyz[i] = cloud.xyz[order[i]];
    shuffled.intensity[i] = cloud.intensity[order[i]];
  }
  const PointCloud b = VoxelDownsample(shuffled, 0.5f);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_LT((a.xyz[i] - b.xyz[i]).norm(), 1e-4f);
  EXPECT_LT(a.size(), cloud.size());
  // No two outputs share a voxel.
  std::set<std::tuple<int, int, int>> cells;
  for (const auto& p : a.xyz)
    cells.insert({int(std::floor(p.x() / 0.5f)), int(std::floor(p.y() / 0.5f)), int(std::floor(p.z() / 0.5f))});
  EXPECT_EQ(cells.size(), a.size());
}

TEST(Bounds, MapBoundsOfRotatedBox) {
  PointCloud c;
  c.push_back({0, 0, 0}, 0);
  c.push_back({2, 1, 1}, 0);
  const Aabb local = Bounds(c);
  EXPECT_EQ(local.max, Eigen::Vector3f(2, 1, 1));
  Pose p = PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                              Eigen::Vector3d(10, 0, 0));
  const Aabb m = MapBounds(local, p);
  EXPECT_NEAR(m.min.x(), 9, 1e-5);
  EXPECT_NEAR(m.max.x(), 10, 1e-5);
  EXPECT_NEAR(m.min.y(), 0, 1e-5);
  EXPECT_NEAR(m.max.y(), 2, 1e-5);
}

TEST(CloudDistance, NearestDistancesMatchBruteForce) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(0, 5);
  PointCloud a, b;
  for (int i = 0; i < 500; ++i) a.push_back({u(rng), u(rng), u(rng)}, 0);
  for (int i = 0; i < 700; ++i) b.push_back({u(rng), u(rng), u(rng)}, 0);
  const auto d = NearestDistances(a, b, 1.0f);
  for (size_t i = 0; i < a.size(); ++i) {
    float best = 1e9;
    for (const auto& q : b.xyz) best = std::min(best, (q - a.xyz[i]).norm());
    if (best <= 1.0f) {
      EXPECT_NEAR(d[i], best, 1e-6);
    } else {
      EXPECT_TRUE(std::isinf(d[i]));
    }
  }
}

}  // namespace
}  // namespace cairn

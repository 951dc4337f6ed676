#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <map>
#include <random>

#include "common/allocator.h"
#include "geometry/cloud_distance.h"
#include "geometry/kdtree.h"
#include "geometry/pose.h"
#include "geometry/radius_grid.h"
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


// A cloud with what sorting must get right: clusters, negative and far
// coordinates (wide keys), several points per cell.
PointCloud AwkwardCloud(std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1, 1);
  PointCloud cloud;
  for (int i = 0; i < 30000; ++i) cloud.push_back({40 * u(rng), 40 * u(rng), 3 * u(rng)}, u(rng));
  for (int i = 0; i < 2000; ++i) cloud.push_back({0.3f * u(rng) - 7, 0.3f * u(rng) + 2, 0.2f * u(rng)}, u(rng));
  for (int i = 0; i < 50; ++i) cloud.push_back({9000 * u(rng), -9000 * u(rng), 500 * u(rng)}, u(rng));
  return cloud;
}

TEST(Voxel, EqualsAMapOfCellsBitForBit) {
  std::mt19937 rng(7);
  const PointCloud cloud = AwkwardCloud(rng);
  for (float v : {0.2f, 0.8f}) {
    // The definition: per voxel, the float64 mean of its points in input order; voxels in key order.
    std::map<std::tuple<int64_t, int64_t, int64_t>, std::tuple<Eigen::Vector3d, double, int>> cells;
    for (size_t i = 0; i < cloud.size(); ++i) {
      const auto k = [&](float c) { return std::clamp<int64_t>(int64_t(std::floor(c * (1.f / v))) + (1 << 20), 0, (1 << 21) - 1); };
      auto& [sum, in, n] = cells[{k(cloud.xyz[i].x()), k(cloud.xyz[i].y()), k(cloud.xyz[i].z())}];
      if (n == 0) sum.setZero(), in = 0;
      sum += cloud.xyz[i].cast<double>(), in += cloud.intensity[i], ++n;
    }
    const PointCloud out = VoxelDownsample(cloud, v);
    ASSERT_EQ(out.size(), cells.size());
    size_t i = 0;
    for (const auto& [key, acc] : cells) {
      const auto& [sum, in, n] = acc;
      EXPECT_EQ(out.xyz[i], (sum / n).cast<float>()) << "voxel " << i;
      EXPECT_EQ(out.intensity[i], static_cast<float>(in / n));
      ++i;
    }
  }
}

TEST(Voxel, IsolatedPointsAreThoseAloneInTheirCell) {
  std::mt19937 rng(8);
  const PointCloud cloud = AwkwardCloud(rng);
  const float cell = 0.5f;
  std::map<std::tuple<int64_t, int64_t, int64_t>, int> count;
  auto key = [&](const Eigen::Vector3f& p) {
    const float inv = 1.f / cell;
    return std::make_tuple(int64_t(std::floor(p.x() * inv)), int64_t(std::floor(p.y() * inv)),
                           int64_t(std::floor(p.z() * inv)));
  };
  for (const auto& p : cloud.xyz) ++count[key(p)];
  for (int min_points : {2, 3}) {
    PointCloud expected;
    for (size_t i = 0; i < cloud.size(); ++i)
      if (count[key(cloud.xyz[i])] >= min_points) expected.push_back(cloud.xyz[i], cloud.intensity[i]);
    const PointCloud out = RemoveIsolatedPoints(cloud, cell, min_points);
    ASSERT_EQ(out.size(), expected.size());
    EXPECT_LT(out.size(), cloud.size());
    for (size_t i = 0; i < out.size(); ++i) ASSERT_EQ(out.xyz[i], expected.xyz[i]) << "point " << i;
  }
}

// AnyWithin answers as NearestWithin does.
TEST(KdTree, NearestWithinIsTheNearestPointInsideTheBound) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-20, 20);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 5000; ++i) pts.emplace_back(u(rng), u(rng), 0.1f * u(rng));
  const KdTree3 tree(pts);
  int inside = 0, outside = 0;
  for (int q = 0; q < 2000; ++q) {
    const Eigen::Vector3f p(u(rng), u(rng), u(rng));
    uint32_t knn_index, index;
    float knn_d2, d2;
    ASSERT_EQ(tree.Knn(p, 1, &knn_index, &knn_d2), 1u);
    for (float bound : {0.25f, 4.f}) {
      const bool found = tree.NearestWithin(p, bound, &index, &d2);
      EXPECT_EQ(found, knn_d2 <= bound);
      EXPECT_EQ(tree.AnyWithin(p, bound), found);
      EXPECT_EQ(tree.AnyWithin(p, knn_d2), true) << "a point exactly at the bound counts";
      if (found) {
        EXPECT_EQ(index, knn_index);
        EXPECT_EQ(d2, knn_d2);
        ++inside;
      } else {
        ++outside;
      }
    }
  }
  EXPECT_GT(inside, 100);
  EXPECT_GT(outside, 100);
  uint32_t index;
  float d2;
  EXPECT_FALSE(KdTree3(std::vector<Eigen::Vector3f>{}).NearestWithin(Eigen::Vector3f::Zero(), 1.f, &index, &d2));
  EXPECT_FALSE(KdTree3(std::vector<Eigen::Vector3f>{}).AnyWithin(Eigen::Vector3f::Zero(), 1.f));
}

// The grid finds exactly the kd-tree's radius neighbours, with the same
// squared distances, for queries inside, at the edge of and outside the
// cloud, and for radii that force wider cubes on a long thin cloud.
TEST(RadiusGrid, FindsTheKdTreesRadiusNeighbours) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-20, 20);
  auto sorted = [](std::vector<std::pair<uint32_t, float>> v) {
    std::sort(v.begin(), v.end());
    return v;
  };
  struct Case {
    float sx, sy, sz, radius;
  };
  for (const Case c : {Case{1, 1, 0.1f, 2.5f}, Case{1, 1, 1, 0.7f}, Case{500, 0.02f, 0.02f, 0.05f}}) {
    std::vector<Eigen::Vector3f> pts;
    for (int i = 0; i < 4000; ++i) pts.emplace_back(c.sx * u(rng), c.sy * u(rng), c.sz * u(rng));
    pts.push_back(pts[6]);  // a duplicate of a query point: both are found
    const KdTree3 tree(pts);
    const RadiusGrid grid(pts, c.radius);
    std::vector<std::pair<uint32_t, float>> a, b;
    size_t found = 0;
    for (int q = 0; q < 1500; ++q) {
      // Cloud points, random points, and points beyond the cloud's box.
      const Eigen::Vector3f p = q % 3 == 0   ? pts[static_cast<size_t>(q)]
                                : q % 3 == 1 ? Eigen::Vector3f(c.sx * u(rng), c.sy * u(rng), c.sz * u(rng))
                                             : Eigen::Vector3f(1.1f * c.sx * u(rng), 1.1f * c.sy * u(rng), 1.5f * u(rng));
      tree.Radius(p, c.radius, &a);
      const size_t n = grid.Radius(p, &b);
      ASSERT_EQ(n, b.size());
      ASSERT_EQ(sorted(a), sorted(b)) << "query " << q << " radius " << c.radius;
      found += b.size();
    }
    EXPECT_GT(found, 500u) << "radius " << c.radius;  // each cloud point finds itself
  }
  std::vector<std::pair<uint32_t, float>> out{{1, 1.f}};
  EXPECT_EQ(RadiusGrid({}, 1.f).Radius(Eigen::Vector3f::Zero(), &out), 0u);
  EXPECT_TRUE(out.empty());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(RadiusGrid({{0, 0, 0}}, 1.f).Radius(Eigen::Vector3f(nan, 0, 0), &out), 0u);
  EXPECT_EQ(RadiusGrid({{0, 0, 0}, {nan, 0, 0}}, 1.f).Radius(Eigen::Vector3f(0.5f, 0, 0), &out), 1u);
  // Extents near float's limit: cubes widened until the grid fits (finite),
  // or one cube searched whole (an extent that overflows to infinity).
  for (const float big : {std::numeric_limits<float>::max() / 4, std::numeric_limits<float>::max()}) {
    const RadiusGrid wide({{-big, 0, 0}, {big, 0, 0}, {1, 0, 0}}, 1.f);
    EXPECT_EQ(wide.Radius(Eigen::Vector3f(1.5f, 0, 0), &out), 1u) << big;
    EXPECT_EQ(wide.Radius(Eigen::Vector3f(big, 0, 0), &out), 1u) << big;
    EXPECT_EQ(wide.Radius(Eigen::Vector3f(0, 5, 0), &out), 0u) << big;
  }
}

TEST(Allocator, GlibcTakesTheConfiguration) {
#if defined(__GLIBC__)
  EXPECT_EQ(ConfigureAllocator({512}), "");
#endif
  EXPECT_EQ(ConfigureAllocator({0}), "");  // 0: nothing to set
  EXPECT_NE(ConfigureAllocator({kMaxKeepFreedMb + 1}), "") << "over the bound: refused, nothing set";
}

}  // namespace
}  // namespace cairn

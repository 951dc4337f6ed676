#include <gtest/gtest.h>

#include <cmath>

#include "map/submap_builder.h"

namespace cairn {
namespace {

// A synthetic world: posts (vertical lines of points) every 4 m on both
// sides of a straight road along x. Each scan sees the posts within 50 m,
// expressed in the sensor frame.
std::vector<Eigen::Vector3d> WorldPosts() {
  std::vector<Eigen::Vector3d> posts;
  for (int i = -20; i < 80; ++i)
    for (double y : {-6.1, 7.1}) posts.emplace_back(4.0 * i + 0.1, y, 0.0);  // off voxel boundaries
  return posts;
}

PointCloud ScanAt(const Pose& pose, const std::vector<Eigen::Vector3d>& posts) {
  PointCloud scan;
  const Pose inv = pose.inverse();
  for (const auto& p : posts) {
    if ((p - pose.translation()).head<2>().norm() > 50) continue;
    for (int k = 0; k < 10; ++k) {
      const Eigen::Vector3d q = p + Eigen::Vector3d(0, 0, 0.3 * k + 0.05);  // off voxel boundaries
      scan.push_back((inv * q).cast<float>(), static_cast<float>(k) / 10);
    }
  }
  return scan;
}

// mount_yaw: the sensor's yaw on the vehicle (the vehicle drives along +x).
std::vector<BuiltSubmap> Drive(const SubmapBuilderConfig& config, double yaw_wobble, double mount_yaw = 0.0) {
  const auto posts = WorldPosts();
  SubmapBuilder builder(config);
  std::vector<BuiltSubmap> out;
  for (int i = 0; i <= 100; ++i) {  // 0.5 m steps: 50 m of travel
    const double x = 0.5 * i;
    const Pose pose = PoseFromQuaternion(
        Eigen::Quaterniond(Eigen::AngleAxisd(mount_yaw + yaw_wobble * std::sin(0.2 * i), Eigen::Vector3d::UnitZ())),
        Eigen::Vector3d(x, 0.1 * std::sin(0.1 * i), 1.8));
    for (auto& s : builder.Add(ScanAt(pose, posts), pose, i * 100'000'000LL)) out.push_back(std::move(s));
  }
  for (auto& s : builder.Finish()) out.push_back(std::move(s));
  return out;
}

TEST(SubmapBuilder, SpacingFrameCropAndVoxel) {
  SubmapBuilderConfig config;
  config.voxel_m = 0.2f;
  const auto submaps = Drive(config, 0.2);
  // 50 m of travel at 5 m spacing: origins at 0, 5, ..., 50 (travel is
  // slightly longer than x because y wobbles).
  ASSERT_GE(submaps.size(), 10u);
  ASSERT_LE(submaps.size(), 11u);
  const auto posts = WorldPosts();
  for (size_t k = 0; k < submaps.size(); ++k) {
    const BuiltSubmap& s = submaps[k];
    EXPECT_EQ(s.sequence, k);
    if (k > 0) {
      const double gap = s.travel_m - submaps[k - 1].travel_m;
      EXPECT_GT(gap, config.spacing_m - 0.6);  // within one scan step of the target
      EXPECT_LT(gap, config.spacing_m + 0.6);
      EXPECT_GE(s.travel_m, config.spacing_m * k - 1e-9);
    }
    ASSERT_FALSE(s.cloud.empty());
    for (size_t i = 0; i < s.cloud.size(); ++i) {
      const Eigen::Vector3f& p = s.cloud.xyz[i];
      EXPECT_LE(p.head<2>().norm(), config.crop_radius_m + 1e-3f);
      // Back in the map frame, every point lies on a post: merged scans
      // were expressed in the reference frame correctly.
      const Eigen::Vector3d m = s.origin * p.cast<double>();
      double best = 1e9;
      for (const auto& post : posts) best = std::min(best, (m - post).head<2>().norm());
      EXPECT_LT(best, 0.15) << "submap " << k << " point " << i;
    }
    // Voxel merging: the same post samples seen from many scans collapse to
    // one point each (posts within the crop x 10 samples).
    size_t samples = 0;
    for (const auto& post : posts)
      if ((s.origin.inverse() * post).head<2>().norm() <= config.crop_radius_m + 0.1) samples += 10;
    EXPECT_LE(s.cloud.size(), samples + samples / 10);
    EXPECT_GE(s.cloud.size(), samples - samples / 10);
  }
}

TEST(SubmapBuilder, Deterministic) {
  const auto a = Drive({}, 0.3);
  const auto b = Drive({}, 0.3);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].cloud.size(), b[k].cloud.size());
    EXPECT_EQ(a[k].origin.matrix(), b[k].origin.matrix());
    for (size_t i = 0; i < a[k].cloud.size(); ++i) EXPECT_EQ(a[k].cloud.xyz[i], b[k].cloud.xyz[i]);
  }
}

TEST(SubmapBuilder, WindowControlsCoverage) {
  SubmapBuilderConfig narrow;
  narrow.window_m = 0.1;  // the reference scan only
  SubmapBuilderConfig wide;
  wide.window_m = 20;
  const auto a = Drive(narrow, 0.0);
  const auto b = Drive(wide, 0.0);
  ASSERT_EQ(a.size(), b.size());
  // The first submap sees posts 50 m ahead only through look-ahead scans
  // (crop is 40 m, so it is equal) but behind it merges nothing extra:
  // wider windows can only add points.
  for (size_t k = 0; k < a.size(); ++k) EXPECT_GE(b[k].cloud.size(), a[k].cloud.size());
}

TEST(SubmapBuilder, TravelYawIsTheDirectionOfTravelInTheSubmapFrame) {
  // A sensor along the road sees travel along x; one mounted 47 degrees to
  // the left (as Boreas') sees it 47 degrees to the right, in every submap.
  for (double mount : {0.0, 0.82, -2.5}) {
    const auto submaps = Drive(SubmapBuilderConfig{}, 0.0, mount);
    ASSERT_GE(submaps.size(), 10u);
    for (const BuiltSubmap& s : submaps)
      EXPECT_NEAR(std::remainder(s.travel_yaw_rad + mount, 2 * M_PI), 0.0, 0.03)
          << "mount " << mount << ", submap " << s.sequence;
  }
}

TEST(SubmapBuilder, StandingStillGivesTravelYawZero) {
  const auto posts = WorldPosts();
  SubmapBuilder builder;
  const Pose pose = PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ())),
                                       Eigen::Vector3d(3, 0, 1.8));
  std::vector<BuiltSubmap> out;
  for (int i = 0; i < 10; ++i)
    for (auto& s : builder.Add(ScanAt(pose, posts), pose, i * 100'000'000LL)) out.push_back(std::move(s));
  for (auto& s : builder.Finish()) out.push_back(std::move(s));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].travel_yaw_rad, 0.0);
}

}  // namespace
}  // namespace cairn

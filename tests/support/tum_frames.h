#pragma once
// The five real TUM RGB-D frames of ../shared/data/tum_fr2_5frames, as the
// camera tests use them: colour image, depth cloud (camera frame) and the
// ground-truth camera pose associated by timestamp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "camera/camera.h"
#include "io/text.h"
#include "io/trajectory.h"

namespace cairn::testing {

inline std::string TumRoot() { return std::string(CAIRN_SHARED_DATA) + "/tum_fr2_5frames"; }

// TUM freiburg2's colour camera.
inline PinholeCamera TumCamera() {
  PinholeCamera c;
  c.width = 640;
  c.height = 480;
  c.fx = 520.9;
  c.fy = 521.0;
  c.cx = 325.1;
  c.cy = 249.7;
  return c;
}

struct TumFrame {
  std::string rgb, pcd;
  Pose camera_in_world;
};

inline std::vector<std::string> SortedFiles(const std::filesystem::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(dir)) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

// Frames in time order; each image gets the ground-truth pose nearest its
// timestamp (the file name), as TUM's association does.
inline std::vector<TumFrame> TumFrames() {
  const auto rgb = SortedFiles(TumRoot() + "/rgb"), pcd = SortedFiles(TumRoot() + "/pcd");
  auto gt = ReadTumTrajectory(TumRoot() + "/groundtruth.txt");
  EXPECT_TRUE(gt.ok()) << gt.error();
  std::vector<TumFrame> out;
  if (!gt.ok() || gt->empty() || rgb.size() != pcd.size()) return out;
  for (size_t i = 0; i < rgb.size(); ++i) {
    int64_t t = 0;
    EXPECT_TRUE(ParseSecondsToNs(std::filesystem::path(rgb[i]).stem().string(), &t)) << rgb[i];
    const auto nearest = std::min_element(gt->begin(), gt->end(), [t](const StampedPose& a, const StampedPose& b) {
      return std::llabs(a.time_ns - t) < std::llabs(b.time_ns - t);
    });
    out.push_back({rgb[i], pcd[i], nearest->pose});
  }
  return out;
}

// A file's bytes (test inputs: a failure to read is a test failure).
inline std::string FileBytes(const std::string& path) {
  auto b = ReadFileBytes(path);
  EXPECT_TRUE(b.ok()) << b.error();
  return b.ok() ? *b : std::string();
}

}  // namespace cairn::testing

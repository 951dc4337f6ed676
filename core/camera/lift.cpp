// Lifting keypoints to 3D through a depth buffer: the map's own LiDAR points
// projected into the keyframe, or a depth image. Eigen only.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "camera/camera.h"

namespace cairn {

namespace {

// Whether (x, y) rounds to a pixel of the image; false for NaN and infinities.
inline bool InImage(double x, double y, const PinholeCamera& cam) {
  return x > -0.5 && y > -0.5 && x < cam.width - 0.5 && y < cam.height - 0.5;
}

// The keypoint's depth from the depths around it, or 0 when there is none
// or the window straddles a depth edge (the keypoint may be on either side).
template <class DepthAt>
float WindowDepth(int u0, int v0, int w, int h, const LiftConfig& c, DepthAt depth_at) {
  float nearest = std::numeric_limits<float>::infinity();
  for (int v = std::max(0, v0 - c.window_px); v <= std::min(h - 1, v0 + c.window_px); ++v)
    for (int u = std::max(0, u0 - c.window_px); u <= std::min(w - 1, u0 + c.window_px); ++u) {
      const float d = depth_at(u, v);
      if (d > 0) nearest = std::min(nearest, d);
    }
  if (!std::isfinite(nearest)) return 0.f;
  const float limit = nearest * (1.f + c.edge_ratio);
  float sum = 0;
  int near = 0;
  for (int v = std::max(0, v0 - c.window_px); v <= std::min(h - 1, v0 + c.window_px); ++v)
    for (int u = std::max(0, u0 - c.window_px); u <= std::min(w - 1, u0 + c.window_px); ++u) {
      const float d = depth_at(u, v);
      if (d <= 0) continue;
      if (d > limit) return 0.f;
      sum += d;
      ++near;
    }
  return near >= c.min_window_points ? sum / near : 0.f;
}

template <class DepthAt>
AnchoredFeatures Lift(const ImageFeatures& f, const PinholeCamera& cam, const LiftConfig& c, DepthAt depth_at) {
  AnchoredFeatures out;
  for (size_t i = 0; i < f.size(); ++i) {
    const Eigen::Vector2f& kp = f.keypoints[i];
    // In range before rounding: undistortion can leave a keypoint at +-inf
    // or NaN, which lround turns into LONG_MIN and the int cast into pixel 0.
    if (!InImage(kp.x(), kp.y(), cam)) continue;
    const int u = static_cast<int>(std::lround(kp.x())), v = static_cast<int>(std::lround(kp.y()));
    const float d = WindowDepth(u, v, cam.width, cam.height, c, depth_at);
    if (d < c.min_depth_m || d > c.max_depth_m) continue;
    const Eigen::Vector3d xc((kp.x() - cam.cx) / cam.fx * d, (kp.y() - cam.cy) / cam.fy * d, d);
    const Eigen::Vector3f x = (cam.camera_in_sensor * xc).cast<float>();
    // A focal length near 0 (CheckCamera only asks for > 0) overflows the
    // float: a stored blob with such a point fails DeserializeAnchoredFeatures
    // and with it the whole map's load.
    if (!x.allFinite()) continue;
    out.points.push_back(x);
    out.descriptors.push_back(f.descriptors[i]);
    out.keypoint.push_back(static_cast<int>(i));
  }
  return out;
}

}  // namespace

AnchoredFeatures LiftFeatures(const ImageFeatures& features, const PinholeCamera& cam, const PointCloud& cloud,
                              const LiftConfig& config) {
  if (features.size() == 0 || cam.width <= 0 || cam.height <= 0) return {};
  // Nearest depth per pixel: a point hidden behind another never anchors a keypoint.
  std::vector<float> buffer(static_cast<size_t>(cam.width) * cam.height, 0.f);
  const Eigen::Isometry3f to_camera = cam.camera_in_sensor.inverse().cast<float>();
  for (const Eigen::Vector3f& p : cloud.xyz) {
    const Eigen::Vector3f q = to_camera * p;
    if (q.z() < config.min_depth_m || q.z() > config.max_depth_m) continue;
    const double x = cam.fx * q.x() / q.z() + cam.cx, y = cam.fy * q.y() / q.z() + cam.cy;
    if (!InImage(x, y, cam)) continue;  // before rounding: lround of a huge value wraps in the int cast
    const int u = static_cast<int>(std::lround(x)), v = static_cast<int>(std::lround(y));
    float& b = buffer[static_cast<size_t>(v) * cam.width + u];
    if (b == 0.f || q.z() < b) b = q.z();
  }
  return Lift(features, cam, config,
              [&](int u, int v) { return buffer[static_cast<size_t>(v) * cam.width + u]; });
}

AnchoredFeatures LiftFeaturesWithDepth(const ImageFeatures& features, const PinholeCamera& cam,
                                       const DepthImage& depth, const LiftConfig& config) {
  if (depth.width != cam.width || depth.height != cam.height) return {};
  return Lift(features, cam, config, [&](int u, int v) { return depth.at(u, v); });
}

void Append(AnchoredFeatures& a, const AnchoredFeatures& b) {
  a.points.insert(a.points.end(), b.points.begin(), b.points.end());
  a.descriptors.insert(a.descriptors.end(), b.descriptors.begin(), b.descriptors.end());
  a.keypoint.insert(a.keypoint.end(), b.keypoint.begin(), b.keypoint.end());
}

namespace {
constexpr char kMagic[4] = {'A', 'N', 'F', '1'};
constexpr size_t kRecord = 3 * sizeof(float) + sizeof(OrbDescriptor);
}  // namespace

std::string SerializeAnchoredFeatures(const AnchoredFeatures& f) {
  std::string out(8 + f.size() * kRecord, '\0');
  std::memcpy(out.data(), kMagic, 4);
  const uint32_t n = static_cast<uint32_t>(f.size());
  std::memcpy(out.data() + 4, &n, 4);
  char* p = out.data() + 8;
  for (size_t i = 0; i < f.size(); ++i, p += kRecord) {
    std::memcpy(p, f.points[i].data(), 3 * sizeof(float));
    std::memcpy(p + 3 * sizeof(float), f.descriptors[i].data(), sizeof(OrbDescriptor));
  }
  return out;
}

Result<AnchoredFeatures> DeserializeAnchoredFeatures(std::string_view blob) {
  if (blob.size() < 8 || std::memcmp(blob.data(), kMagic, 4) != 0)
    return Error{"orb_anchored blob: bad magic (expected ANF1)"};
  uint32_t n = 0;
  std::memcpy(&n, blob.data() + 4, 4);
  if (blob.size() != 8 + static_cast<size_t>(n) * kRecord)
    return Error{"orb_anchored blob: " + std::to_string(blob.size()) + " bytes for " + std::to_string(n) + " features"};
  AnchoredFeatures f;
  f.points.resize(n);
  f.descriptors.resize(n);
  const char* p = blob.data() + 8;
  for (uint32_t i = 0; i < n; ++i, p += kRecord) {
    std::memcpy(f.points[i].data(), p, 3 * sizeof(float));
    std::memcpy(f.descriptors[i].data(), p + 3 * sizeof(float), sizeof(OrbDescriptor));
    if (!f.points[i].allFinite()) return Error{"orb_anchored blob: feature " + std::to_string(i) + " is not finite"};
  }
  return f;
}

}  // namespace cairn

// FPFH (Rusu et al. 2009) computed only where verification needs it: at the
// keypoints, over the registration cloud whose normals PrepareGicpCloud
// already estimated. The SPFH of a surface point is computed once, when the
// first keypoint neighbourhood reaches it.
#include <algorithm>
#include <cmath>

#include "descriptors/keypoints.h"
#include "descriptors/local_features.h"

namespace cairn {
namespace {

constexpr int kBins = 11;  // per angle; 3 x 11 = 33, as PCL's FPFHSignature33
using Histogram = Eigen::Matrix<float, 1, 3 * kBins>;

int Bin(float unit) {  // unit in [0, 1]
  return std::clamp(static_cast<int>(std::floor(kBins * unit)), 0, kBins - 1);
}

// The Darboux-frame angles of a point pair (PCL's computePairFeatures):
// the frame is built on the normal that makes the smaller angle with the
// line between the points, so the features do not depend on pair order.
bool PairFeatures(const Eigen::Vector3f& p1, const Eigen::Vector3f& n1, const Eigen::Vector3f& p2,
                  const Eigen::Vector3f& n2, float* f1, float* f2, float* f3) {
  Eigen::Vector3f dp = p2 - p1;
  const float len = dp.norm();
  if (len == 0.f) return false;
  Eigen::Vector3f a = n1, b = n2;
  const float angle1 = n1.dot(dp) / len, angle2 = n2.dot(dp) / len;
  // acos falls as its argument rises: acos|a1| > acos|a2| exactly when |a1| < |a2|.
  if (std::abs(angle1) < std::abs(angle2)) {
    std::swap(a, b);
    dp = -dp;
    *f3 = -angle2;
  } else {
    *f3 = angle1;
  }
  Eigen::Vector3f v = dp.cross(a);
  const float vn = v.norm();
  if (vn == 0.f) return false;
  v /= vn;
  const Eigen::Vector3f w = a.cross(v);
  *f2 = v.dot(b);
  *f1 = std::atan2(w.dot(b), a.dot(b));
  return true;
}

}  // namespace

Result<LocalFeatures> ComputeSparseFpfh(const GicpCloud& surface, const FpfhConfig& c) {
  LocalFeatures out;
  out.features.resize(0, 3 * kBins);
  if (surface.points.size() < 10 || surface.normals.size() != surface.points.size() || !surface.tree) return out;
  const float r2max = c.max_radius_m * c.max_radius_m;
  std::vector<Eigen::Vector3f> cropped;
  cropped.reserve(surface.points.size());
  for (const auto& p : surface.points)
    if (p.head<2>().squaredNorm() <= r2max) cropped.push_back(p);
  const std::vector<Eigen::Vector3f> keys = SelectKeypoints(cropped, c);
  if (keys.empty()) return out;

  const size_t n = surface.points.size();
  std::vector<Histogram> spfh(n);
  std::vector<char> state(n, 0);  // 0: not computed, 1: computed, 2: no valid pairs
  std::vector<std::pair<uint32_t, float>> nn, nn2;
  auto valid = [&](uint32_t i) { return surface.normals[i].squaredNorm() > 0.5f; };
  auto compute_spfh = [&](uint32_t i) {
    surface.tree->Radius(surface.points[i], c.feature_radius_m, &nn2);
    Histogram h = Histogram::Zero();
    int pairs = 0;
    for (const auto& [j, d2] : nn2) {
      if (j == i || !valid(j)) continue;
      float f1, f2, f3;
      if (!PairFeatures(surface.points[i], surface.normals[i], surface.points[j], surface.normals[j], &f1, &f2, &f3))
        continue;
      h[Bin((f1 + static_cast<float>(M_PI)) / (2.f * static_cast<float>(M_PI)))] += 1.f;
      h[kBins + Bin((f2 + 1.f) * 0.5f)] += 1.f;
      h[2 * kBins + Bin((f3 + 1.f) * 0.5f)] += 1.f;
      ++pairs;
    }
    if (pairs == 0) {
      state[i] = 2;
      return;
    }
    spfh[i] = h * (100.f / pairs);
    state[i] = 1;
  };

  out.features.resize(static_cast<Eigen::Index>(keys.size()), 3 * kBins);
  Eigen::Index rows = 0;
  for (const Eigen::Vector3f& k : keys) {
    surface.tree->Radius(k, c.feature_radius_m, &nn);
    Histogram acc = Histogram::Zero();
    for (const auto& [j, d2] : nn) {
      if (!valid(j)) continue;
      if (state[j] == 0) compute_spfh(j);
      if (state[j] != 1) continue;
      acc += spfh[j] / std::max(std::sqrt(d2), 0.05f);  // nearer neighbours count more
    }
    // Each angle's histogram sums to 100, as PCL weights them.
    for (int a = 0; a < 3; ++a) {
      const float sum = acc.segment<kBins>(a * kBins).sum();
      if (sum > 0.f) acc.segment<kBins>(a * kBins) *= 100.f / sum;
    }
    const float norm = acc.norm();
    if (!std::isfinite(norm) || norm == 0.f) continue;
    out.features.row(rows++) = acc / norm;
    out.keypoints.push_back(k);
  }
  out.features.conservativeResize(rows, 3 * kBins);
  return out;
}

}  // namespace cairn

// FPFH (Rusu et al. 2009) computed only where verification needs it: at the
// keypoints, over the registration cloud whose normals PrepareGicpCloud
// already estimated. SPFH only for the points some keypoint neighbourhood
// reaches, each pair among them computed once.
#include <algorithm>
#include <array>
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

// atan2 to within 1e-5 rad (an odd minimax polynomial on [0, 1]): the angle
// only picks one of 11 bins 0.57 rad wide, and libm's atan2 was a fifth of
// the features' time.
float BinAtan2(float y, float x) {
  const float ax = std::abs(x), ay = std::abs(y);
  const float hi = std::max(ax, ay);
  if (hi == 0.f) return 0.f;
  const float a = std::min(ax, ay) / hi, s = a * a;
  float r = a * (0.99997726f + s * (-0.33262347f + s * (0.19354346f + s * (-0.11643287f + s * (0.05265332f +
                                                                                             s * -0.01172120f)))));
  if (ay > ax) r = static_cast<float>(M_PI_2) - r;
  if (x < 0.f) r = static_cast<float>(M_PI) - r;
  return y < 0.f ? -r : r;
}

// The Darboux-frame angles of a point pair (PCL's computePairFeatures):
// the frame is built on the normal that makes the smaller angle with the
// line between the points, so the features do not depend on pair order,
// except on a tie (*tie set), where the first point's normal is taken.
bool PairFeatures(const Eigen::Vector3f& p1, const Eigen::Vector3f& n1, const Eigen::Vector3f& p2,
                  const Eigen::Vector3f& n2, float* f1, float* f2, float* f3, bool* tie = nullptr) {
  Eigen::Vector3f dp = p2 - p1;
  const float len = dp.norm();
  if (len == 0.f) return false;
  Eigen::Vector3f a = n1, b = n2;
  const float angle1 = n1.dot(dp) / len, angle2 = n2.dot(dp) / len;
  if (tie) *tie = std::abs(angle1) == std::abs(angle2);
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
  *f1 = BinAtan2(w.dot(b), a.dot(b));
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
  auto valid = [&](uint32_t i) { return surface.normals[i].squaredNorm() > 0.5f; };
  // The keypoints' neighbourhoods, and the points whose SPFH they need.
  std::vector<std::vector<std::pair<uint32_t, float>>> hoods(keys.size());
  std::vector<char> needed(n, 0);
  for (size_t k = 0; k < keys.size(); ++k) {
    surface.tree->Radius(keys[k], c.feature_radius_m, &hoods[k]);
    for (const auto& [j, d2] : hoods[k]) needed[j] = valid(j);
  }
  // SPFH of every needed point. A pair's features do not depend on its
  // order and radius neighbourhoods are symmetric, so a pair of two needed
  // points is computed once, by the first, and counted in both histograms.
  std::vector<Histogram> spfh(n, Histogram::Zero());
  std::vector<int> pairs(n, 0);
  std::vector<std::pair<uint32_t, float>> nn;
  auto pair_bins = [&](uint32_t a, uint32_t b, std::array<int, 3>* bins, bool* tie) {
    float f1, f2, f3;
    if (!PairFeatures(surface.points[a], surface.normals[a], surface.points[b], surface.normals[b], &f1, &f2, &f3, tie))
      return false;
    *bins = {Bin((f1 + static_cast<float>(M_PI)) / (2.f * static_cast<float>(M_PI))), kBins + Bin((f2 + 1.f) * 0.5f),
             2 * kBins + Bin((f3 + 1.f) * 0.5f)};
    return true;
  };
  for (uint32_t i = 0; i < n; ++i) {
    if (!needed[i]) continue;
    surface.tree->Radius(surface.points[i], c.feature_radius_m, &nn);
    Histogram& h = spfh[i];
    for (const auto& [j, d2] : nn) {
      if (j == i || !valid(j) || (needed[j] && j < i)) continue;
      std::array<int, 3> bins;
      bool tie = false;
      const bool ok = pair_bins(i, j, &bins, &tie);
      if (ok) {
        for (int b : bins) h[b] += 1.f;
        ++pairs[i];
      }
      // From j's side the pair is the same unless its angles tie.
      if (needed[j] && (tie ? pair_bins(j, i, &bins, nullptr) : ok)) {
        for (int b : bins) spfh[j][b] += 1.f;
        ++pairs[j];
      }
    }
    if (pairs[i] > 0) h *= 100.f / pairs[i];  // every pair with an earlier point is in by now
  }

  out.features.resize(static_cast<Eigen::Index>(keys.size()), 3 * kBins);
  Eigen::Index rows = 0;
  for (size_t k = 0; k < keys.size(); ++k) {
    Histogram acc = Histogram::Zero();
    for (const auto& [j, d2] : hoods[k]) {
      if (!needed[j] || pairs[j] == 0) continue;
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
    out.keypoints.push_back(keys[k]);
  }
  out.features.conservativeResize(rows, 3 * kBins);
  return out;
}

}  // namespace cairn

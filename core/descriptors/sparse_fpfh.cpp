// FPFH (Rusu et al. 2009) computed only where verification needs it: at the
// keypoints, over the registration cloud whose normals PrepareGicpCloud
// already estimated. SPFH only for the points some keypoint neighbourhood
// reaches, each pair among them computed once.
#include <algorithm>
#include <array>
#include <cmath>
#include <span>

#include "descriptors/keypoints.h"
#include "descriptors/local_features.h"
#include "geometry/radius_grid.h"

namespace cairn {
namespace {

constexpr int kBins = 11;  // per angle; 3 x 11 = 33, as PCL's FPFHSignature33
using Histogram = Eigen::Matrix<float, 1, 3 * kBins>;

// Truncation is floor for the values that are not clamped to bin 0, and
// std::floor is a call into libm on plain x86-64 (SSE2).
int Bin(float unit) {  // unit in [0, 1]
  return std::clamp(static_cast<int>(kBins * unit), 0, kBins - 1);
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
  const float len2 = dp.squaredNorm();
  if (len2 == 0.f) return false;
  const float inv_len = 1.f / std::sqrt(len2);
  Eigen::Vector3f a = n1, b = n2;
  const float angle1 = n1.dot(dp) * inv_len, angle2 = n2.dot(dp) * inv_len;
  if (tie) *tie = std::abs(angle1) == std::abs(angle2);
  // acos falls as its argument rises: acos|a1| > acos|a2| exactly when |a1| < |a2|.
  if (std::abs(angle1) < std::abs(angle2)) {
    std::swap(a, b);
    dp = -dp;
    *f3 = -angle2;
  } else {
    *f3 = angle1;
  }
  // v = dp x a and w = a x v, both left unnormalised: f2 is v's unit vector
  // dotted with b, and atan2 does not change when both of its arguments are
  // scaled by |v| (one division instead of four).
  const Eigen::Vector3f v = dp.cross(a);
  const float vn2 = v.squaredNorm();
  if (vn2 == 0.f) return false;
  const float vn = std::sqrt(vn2);
  *f2 = v.dot(b) / vn;
  *f1 = BinAtan2(a.cross(v).dot(b), a.dot(b) * vn);
  return true;
}

using Hood = std::vector<std::pair<uint32_t, float>>;  // (index, squared distance)
using HoodView = std::span<const std::pair<uint32_t, float>>;  // a Hood, or a run of a flat buffer of them

// The keypoints of a prepared or thinned surface and their neighbourhoods,
// and which points those reach (positions only: normals not needed yet).
struct KeypointHoods {
  std::vector<Eigen::Vector3f> keys;
  std::vector<Hood> hoods;
  std::vector<char> reached;
};

KeypointHoods FindKeypointHoods(const GicpCloud& surface, const RadiusGrid& grid, const FpfhConfig& c) {
  KeypointHoods out;
  const float r2max = c.max_radius_m * c.max_radius_m;
  std::vector<Eigen::Vector3f> cropped;
  cropped.reserve(surface.points.size());
  for (const auto& p : surface.points)
    if (p.head<2>().squaredNorm() <= r2max) cropped.push_back(p);
  out.keys = SelectKeypoints(cropped, c);
  out.hoods.resize(out.keys.size());
  out.reached.assign(surface.points.size(), 0);
  for (size_t k = 0; k < out.keys.size(); ++k) {
    grid.Radius(out.keys[k], &out.hoods[k]);
    for (const auto& [j, d2] : out.hoods[k]) out.reached[j] = 1;
  }
  return out;
}

// FPFH at the keypoints. hood_of(i) gives point i's neighbours within the
// feature radius (a HoodView), for every needed point, in increasing i.
template <class HoodOf>
LocalFeatures FpfhAtKeypoints(const GicpCloud& surface, const KeypointHoods& kh, HoodOf&& hood_of) {
  LocalFeatures out;
  const size_t n = surface.points.size();
  auto valid = [&](uint32_t i) { return surface.normals[i].squaredNorm() > 0.5f; };
  std::vector<char> needed(n, 0);
  for (uint32_t i = 0; i < n; ++i) needed[i] = kh.reached[i] && valid(i);
  // SPFH of every needed point. A pair's features do not depend on its
  // order and radius neighbourhoods are symmetric, so a pair of two needed
  // points is computed once, by the first, and counted in both histograms.
  std::vector<Histogram> spfh(n, Histogram::Zero());
  std::vector<int> pairs(n, 0);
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
    const HoodView nn = hood_of(i);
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

  out.features.resize(static_cast<Eigen::Index>(kh.keys.size()), 3 * kBins);
  Eigen::Index rows = 0;
  for (size_t k = 0; k < kh.keys.size(); ++k) {
    Histogram acc = Histogram::Zero();
    for (const auto& [j, d2] : kh.hoods[k]) {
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
    out.keypoints.push_back(kh.keys[k]);
  }
  out.features.conservativeResize(rows, 3 * kBins);
  return out;
}

// The k nearest of a neighbourhood (size >= k), nearest first. Most of a
// feature neighbourhood lies beyond the k nearest: those within near2 are
// gathered first (no branch), and when they hold k the k nearest are among
// them. Then insertion into a sorted run, as a k-nearest search keeps its
// result; a later neighbour at the same distance stays behind an earlier one.
void NearestK(const Hood& hood, size_t k, float near2, Hood* scratch, uint32_t* idx, float* d2) {
  scratch->resize(hood.size());
  size_t near = 0;
  for (const auto& e : hood) {
    (*scratch)[near] = e;
    near += e.second < near2;
  }
  const auto* from = near >= k ? scratch->data() : hood.data();
  const size_t count = near >= k ? near : hood.size();
  size_t m = 0;
  for (size_t e = 0; e < count; ++e) {
    const auto [j, d] = from[e];
    if (m == k && d >= d2[k - 1]) continue;
    size_t at = m < k ? m++ : k - 1;
    for (; at > 0 && d2[at - 1] > d; --at) idx[at] = idx[at - 1], d2[at] = d2[at - 1];
    idx[at] = j, d2[at] = d;
  }
}

bool Featurable(const GicpCloud& surface) {
  return surface.points.size() >= 10 && surface.normals.size() == surface.points.size() && surface.tree;
}

LocalFeatures NoFeatures() {
  LocalFeatures out;
  out.features.resize(0, 3 * kBins);
  return out;
}

}  // namespace

Result<LocalFeatures> ComputeSparseFpfh(const GicpCloud& surface, const FpfhConfig& c) {
  if (!Featurable(surface)) return NoFeatures();
  const RadiusGrid grid(surface.points, c.feature_radius_m);
  const KeypointHoods kh = FindKeypointHoods(surface, grid, c);
  if (kh.keys.empty()) return NoFeatures();
  Hood nn;
  return FpfhAtKeypoints(surface, kh, [&](uint32_t i) {
    grid.Radius(surface.points[i], &nn);
    return HoodView(nn);
  });
}

Result<SurfaceFeatures> ComputeSurfaceAndSparseFpfh(const PointCloud& cloud, const GicpConfig& gicp,
                                                    const FpfhConfig& c) {
  SurfaceFeatures out{ThinGicpCloud(cloud, gicp), NoFeatures()};
  GicpCloud& surface = out.surface;
  const size_t n = surface.points.size(), k = static_cast<size_t>(gicp.covariance_neighbors);
  // Keypoints and their neighbourhoods need positions only. Then every point
  // searches the feature radius on the grid: a point a neighbourhood
  // reaches keeps that search for its SPFH, and every point takes its k
  // nearest from it when the radius holds k (the k nearest of the whole
  // cloud then lie inside it); the others ask the tree.
  const RadiusGrid grid(surface.points, c.feature_radius_m);
  const KeypointHoods kh = n >= 10 ? FindKeypointHoods(surface, grid, c) : KeypointHoods{};
  std::vector<size_t> first(n + 1, 0);  // point i's kept neighbourhood: flat[first[i], first[i + 1])
  Hood flat, nn, scratch;
  // About the k nearest's reach on a cloud thinned to voxel_m (10 nearest
  // within 2 voxels on a surface); only a shortcut, never a bound.
  const float near2 = 4.f * gicp.voxel_m * gicp.voxel_m;
  std::vector<uint32_t> idx(k);
  std::vector<float> d2(k);
  for (uint32_t i = 0; i < n; ++i) {
    first[i] = flat.size();
    grid.Radius(surface.points[i], &nn);
    if (!kh.keys.empty() && kh.reached[i]) flat.insert(flat.end(), nn.begin(), nn.end());
    if (nn.size() >= k) {
      NearestK(nn, k, near2, &scratch, idx.data(), d2.data());
      EstimateSurface(&surface, i, idx.data(), k);
      continue;
    }
    EstimateSurface(&surface, i, idx.data(), surface.tree->Knn(surface.points[i], k, idx.data(), d2.data()));
  }
  first[n] = flat.size();
  if (kh.keys.empty()) return out;  // also when n < 10, as ComputeSparseFpfh
  out.features =
      FpfhAtKeypoints(surface, kh, [&](uint32_t i) { return HoodView(flat).subspan(first[i], first[i + 1] - first[i]); });
  return out;
}

}  // namespace cairn

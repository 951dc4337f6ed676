#include "rerank/spectral.h"

#include <algorithm>
#include <numeric>

namespace cairn {

Eigen::VectorXf LeadingEigenvector(const Eigen::MatrixXf& m, int iterations) {
  Eigen::VectorXf v = Eigen::VectorXf::Ones(m.rows()).normalized();
  for (int i = 0; i < iterations; ++i) {
    Eigen::VectorXf w = m * v;
    const float n = w.norm();
    if (n == 0.f) break;
    v = w / n;
  }
  return v;
}

Verification VerifySpectral(const LocalFeatures& q, const LocalFeatures& c, const SpectralConfig& config) {
  Verification out;
  if (q.size() < 3 || c.size() < 3 || q.features.cols() != c.features.cols()) return out;
  // Nearest candidate feature for each query feature: features are unit
  // vectors, so the nearest in L2 is the largest dot product.
  const Eigen::MatrixXf sim = q.features * c.features.transpose();
  for (Eigen::Index i = 0; i < sim.rows(); ++i) {
    Eigen::Index j;
    sim.row(i).maxCoeff(&j);
    out.correspondences.push_back({static_cast<int>(i), static_cast<int>(j), 0.f});
  }
  return VerifyCorrespondences(q.keypoints, c.keypoints, std::move(out.correspondences), config);
}

Verification VerifyCorrespondences(const std::vector<Eigen::Vector3f>& qk, const std::vector<Eigen::Vector3f>& ck,
                                   std::vector<Correspondence> correspondences, const SpectralConfig& config) {
  Verification out;
  out.correspondences = std::move(correspondences);
  if (config.max_correspondences > 0 && out.correspondences.size() > static_cast<size_t>(config.max_correspondences))
    out.correspondences.resize(config.max_correspondences);
  const int n = static_cast<int>(out.correspondences.size());
  if (n < 3) return out;
  const float inv_thr2 = 1.f / (config.length_threshold_m * config.length_threshold_m);
  Eigen::MatrixXf m = Eigen::MatrixXf::Zero(n, n);
  for (int a = 0; a < n; ++a) {
    const auto& ca = out.correspondences[a];
    for (int b = a + 1; b < n; ++b) {
      const auto& cb = out.correspondences[b];
      const float dq = (qk[ca.query] - qk[cb.query]).norm();
      const float dc = (ck[ca.candidate] - ck[cb.candidate]).norm();
      const float diff = dq - dc;
      const float v = 1.f - diff * diff * inv_thr2;
      if (v > 0.f) m(a, b) = m(b, a) = v;
    }
  }
  const Eigen::VectorXf v = LeadingEigenvector(m, config.power_iterations);
  out.score = v.dot(m * v) / static_cast<float>(n);
  for (int a = 0; a < n; ++a) out.correspondences[a].weight = v[a];
  // Greedy consistent set in eigenvector order (Leordeanu & Hebert).
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return v[a] > v[b]; });
  const float floor = 0.1f * v[order.front()];
  for (int a : order) {
    if (v[a] < floor || v[a] <= 0.f) break;
    bool consistent = true;
    for (int b : out.inliers)
      if (m(a, b) <= 0.f) {
        consistent = false;
        break;
      }
    if (consistent) out.inliers.push_back(a);
  }
  return out;
}

}  // namespace cairn

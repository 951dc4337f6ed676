#pragma once
// Spectral geometric verification (Leordeanu & Hebert 2005; SpectralGV,
// Vidanapathirana et al. 2023): putative correspondences by nearest
// neighbour in feature space, scored by how consistently they preserve
// pairwise lengths. Training-free and nearly flat in cost as k grows.
#include <Eigen/Core>
#include <vector>

#include "descriptors/local_features.h"

namespace cairn {

struct SpectralConfig {
  float length_threshold_m = 1.0f;  // d_thr: keypoints are voxel centroids, repeatable to ~0.5 m
  int power_iterations = 10;
  int max_correspondences = 0;  // 0: every query keypoint
};

struct Correspondence {
  int query = 0, candidate = 0;
  float weight = 0.f;  // eigenvector entry
};

struct Verification {
  float score = 0.f;  // v'Mv / n, the leading eigenvalue per correspondence
  std::vector<Correspondence> correspondences;
  std::vector<int> inliers;  // indices into correspondences: a mutually consistent set
};

Verification VerifySpectral(const LocalFeatures& query, const LocalFeatures& candidate,
                            const SpectralConfig& config = {});
// The same scoring of correspondences found otherwise (e.g. ORB matches of
// keypoints lifted to 3D): query[c.query] <-> candidate[c.candidate].
Verification VerifyCorrespondences(const std::vector<Eigen::Vector3f>& query,
                                   const std::vector<Eigen::Vector3f>& candidate,
                                   std::vector<Correspondence> correspondences, const SpectralConfig& config = {});

// Leading eigenvector of a symmetric non-negative matrix by power iteration
// from the all-ones vector, unit norm.
Eigen::VectorXf LeadingEigenvector(const Eigen::MatrixXf& m, int iterations);

}  // namespace cairn

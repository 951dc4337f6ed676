#pragma once
// Query perturbations of the robustness protocol (after LPR-Mate): random
// yaw with small roll/pitch, random downsampling, outliers near structure.
// Each returns the perturbed cloud and the rotation applied, so the ground
// truth pose of the perturbed query is pose * rotation^-1.
#include <cstdint>
#include <string>
#include <vector>

#include "common/result.h"
#include "geometry/point_cloud.h"
#include "geometry/pose.h"

namespace cairn::eval {

struct Perturbation {
  std::string name = "clean";  // clean, yaw30, yaw180, down50, down80, outliers256
  double max_yaw_deg = 0, max_tilt_deg = 0;
  double keep_fraction = 1.0;
  int outliers = 0;
  double outlier_radius_m = 0.05;
};

// The six conditions reported beside each other.
std::vector<Perturbation> StandardPerturbations();
Result<Perturbation> PerturbationByName(const std::string& name);

struct Perturbed {
  PointCloud cloud;
  Pose applied = Pose::Identity();  // p_perturbed = applied * p_original
};

// Deterministic in (seed, query index).
Perturbed Perturb(const PointCloud& cloud, const Perturbation& p, uint64_t seed);

}  // namespace cairn::eval

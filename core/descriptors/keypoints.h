#pragma once
// Keypoint selection shared by the local feature recipes: points clear of
// the local ground (structure, not road), one per keypoint voxel, thinned by
// deterministic farthest-point sampling.
#include <Eigen/Core>
#include <vector>

#include "descriptors/local_features.h"

namespace cairn {

// Keypoint positions of a surface cloud (already cropped to max_radius_m).
std::vector<Eigen::Vector3f> SelectKeypoints(const std::vector<Eigen::Vector3f>& surface, const FpfhConfig& config);

}  // namespace cairn

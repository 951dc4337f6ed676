#pragma once
// Weighted rigid alignment (Kabsch/Umeyama without scale): the pose T that
// minimises sum w_i |T src_i - dst_i|^2.
#include <Eigen/Core>
#include <vector>

#include "common/result.h"
#include "geometry/pose.h"

namespace cairn {

Result<Pose> WeightedUmeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                             const std::vector<double>& weights);

}  // namespace cairn

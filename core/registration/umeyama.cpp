#include "registration/umeyama.h"

#include <Eigen/SVD>

namespace cairn {

Result<Pose> WeightedUmeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                             const std::vector<double>& w) {
  if (src.size() != dst.size() || src.size() != w.size()) return MakeError("WeightedUmeyama: input sizes differ");
  if (src.size() < 3) return MakeError("WeightedUmeyama: need at least 3 correspondences");
  double wsum = 0;
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), md = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    if (!(w[i] >= 0)) return MakeError("WeightedUmeyama: weights must be non-negative");
    wsum += w[i];
    ms += w[i] * src[i];
    md += w[i] * dst[i];
  }
  if (wsum <= 0) return MakeError("WeightedUmeyama: all weights are zero");
  ms /= wsum;
  md /= wsum;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < src.size(); ++i) cov += w[i] * (dst[i] - md) * (src[i] - ms).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (svd.singularValues()(1) < 1e-9 * std::max(1.0, svd.singularValues()(0)))
    return MakeError("WeightedUmeyama: correspondences are collinear; rotation is not determined");
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) d(2, 2) = -1;
  Pose t = Pose::Identity();
  t.linear() = svd.matrixU() * d * svd.matrixV().transpose();
  t.translation() = md - t.linear() * ms;
  return t;
}

}  // namespace cairn

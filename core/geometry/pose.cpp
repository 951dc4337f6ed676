#include "geometry/pose.h"

#include <Eigen/SVD>
#include <cmath>
#include <cstdio>

namespace cairn {

Pose PoseFromQuaternion(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) {
  Pose p = Pose::Identity();
  p.linear() = q.normalized().toRotationMatrix();
  p.translation() = t;
  return p;
}

Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Result<Pose> PoseFromMatrix(const Eigen::Matrix4d& m, double tol) {
  if (!m.allFinite()) return MakeError("pose matrix has NaN or Inf entries");
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const double ortho = (r * r.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (ortho > tol || r.determinant() <= 0) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "rotation part is not a proper rotation (|R R^T - I|max = %.3g, det = %.3g)", ortho,
                  r.determinant());
    return MakeError(buf);
  }
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > tol)
    return MakeError("bottom row of pose matrix is not [0 0 0 1]");
  Pose p = Pose::Identity();
  p.linear() = NearestRotation(r);  // absorb text rounding
  p.translation() = m.topRightCorner<3, 1>();
  return p;
}

Result<Pose> PoseFromKittiRow(const std::array<double, 12>& row, double tol) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = row[r * 4 + c];
  return PoseFromMatrix(m, tol);
}

std::array<double, 12> PoseToKittiRow(const Pose& pose) {
  std::array<double, 12> row{};
  const Eigen::Matrix4d m = pose.matrix();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) row[r * 4 + c] = m(r, c);
  return row;
}

std::string FormatKittiRow(const Pose& pose) {
  std::string out;
  char buf[40];
  const auto row = PoseToKittiRow(pose);
  for (size_t i = 0; i < row.size(); ++i) {
    std::snprintf(buf, sizeof buf, i ? " %.9e" : "%.9e", row[i]);
    out += buf;
  }
  return out;
}

std::string FormatTumLine(double timestamp_s, const Pose& pose) {
  const Eigen::Quaterniond q(pose.linear());
  const Eigen::Vector3d t = pose.translation();
  char buf[256];
  std::snprintf(buf, sizeof buf, "%.6f %.9g %.9g %.9g %.9g %.9g %.9g %.9g", timestamp_s, t.x(), t.y(), t.z(), q.x(),
                q.y(), q.z(), q.w());
  return buf;
}

double Yaw(const Pose& pose) {
  const Eigen::Vector3d x = pose.linear().col(0);
  return std::atan2(x.y(), x.x());
}

double RotationAngle(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

}  // namespace cairn

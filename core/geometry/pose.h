#pragma once
// SE(3) poses on Eigen. A Pose maps points from its local frame into the
// parent (map) frame: p_map = pose * p_local.
#include <Eigen/Geometry>
#include <array>
#include <string>

#include "common/result.h"

namespace cairn {

using Pose = Eigen::Isometry3d;

Pose PoseFromQuaternion(const Eigen::Quaterniond& q, const Eigen::Vector3d& t);
// Rotation part of `m` must be orthonormal within `tol`; the bottom row [0 0 0 1].
Result<Pose> PoseFromMatrix(const Eigen::Matrix4d& m, double tol = 1e-3);
// KITTI poses.txt row: r00 r01 r02 tx r10 ... tz (row-major 3x4).
Result<Pose> PoseFromKittiRow(const std::array<double, 12>& row, double tol = 1e-3);
std::array<double, 12> PoseToKittiRow(const Pose& pose);
std::string FormatKittiRow(const Pose& pose);
// TUM line: "timestamp tx ty tz qx qy qz qw".
std::string FormatTumLine(double timestamp_s, const Pose& pose);
// Nearest proper rotation to `m` (SVD), for re-orthonormalising parsed rows.
Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m);
// Rotation about z of the pose's x-axis in its parent frame, radians.
double Yaw(const Pose& pose);
// Angle of the relative rotation between two poses, radians.
double RotationAngle(const Pose& a, const Pose& b);

}  // namespace cairn

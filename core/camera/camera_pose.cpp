// PnP and its covariance: the second translation unit of the camera path
// that includes OpenCV (calib3d).
#include "camera/camera_pose.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <algorithm>
#include <limits>

namespace cairn {

CAIRN_POPCNT_CLONES std::vector<std::pair<int, int>> MatchFeatures(const std::vector<OrbDescriptor>& query,
                                               const std::vector<OrbDescriptor>& map, const FeatureMatchConfig& c) {
  std::vector<std::pair<int, int>> out;
  if (query.empty() || map.size() < 2) return out;
  std::vector<int> best_q(map.size(), -1), best_qd(map.size(), 257);
  std::vector<int> q_best(query.size(), -1), q_d1(query.size(), 257), q_d2(query.size(), 257);
  for (size_t i = 0; i < query.size(); ++i) {
    int b1 = 257, b2 = 257, bi = -1;
    for (size_t j = 0; j < map.size(); ++j) {
      const int h = Hamming(query[i], map[j]);
      if (h < b1) {
        b2 = b1;
        b1 = h;
        bi = static_cast<int>(j);
      } else if (h < b2) {
        b2 = h;
      }
      if (h < best_qd[j]) {
        best_qd[j] = h;
        best_q[j] = static_cast<int>(i);
      }
    }
    q_best[i] = bi;
    q_d1[i] = b1;
    q_d2[i] = b2;
  }
  for (size_t i = 0; i < query.size(); ++i) {
    const int j = q_best[i];
    if (j < 0 || q_d1[i] > c.max_hamming) continue;
    if (q_d1[i] >= c.ratio * q_d2[i]) continue;
    if (c.mutual && best_q[j] != static_cast<int>(i)) continue;
    out.emplace_back(static_cast<int>(i), j);
  }
  return out;
}

namespace {

// Pixel of a frame point seen by the camera of a sensor at `sensor_in_frame`.
Eigen::Vector2d Project(const Eigen::Vector3d& x, const Pose& camera_in_frame, const PinholeCamera& c, bool* in_front) {
  const Eigen::Vector3d p = camera_in_frame.inverse() * x;
  if (in_front) *in_front = p.z() > 1e-6;
  return {c.fx * p.x() / p.z() + c.cx, c.fy * p.y() / p.z() + c.cy};
}

// A left perturbation [dt, dtheta] of a pose in its parent frame.
Pose Perturb(const Pose& pose, const Eigen::Matrix<double, 6, 1>& d) {
  Pose out = pose;
  out.translation() += d.head<3>();
  const double a = d.tail<3>().norm();
  if (a > 0) out.linear() = Eigen::AngleAxisd(a, d.tail<3>() / a).toRotationMatrix() * pose.linear();
  return out;
}

}  // namespace

Eigen::Matrix<double, 6, 6> ReprojectionCovariance(const std::vector<Eigen::Vector3d>& points,
                                                   const std::vector<Eigen::Vector2d>& pixels,
                                                   const PinholeCamera& camera, const Pose& sensor_in_frame,
                                                   double min_pixel_sigma, double* rmse_px) {
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  const size_t n = points.size();
  const Pose cam = sensor_in_frame * camera.camera_in_sensor;
  double ss = 0;
  Eigen::MatrixXd j(2 * n, 6);
  for (size_t i = 0; i < n; ++i) ss += (Project(points[i], cam, camera, nullptr) - pixels[i]).squaredNorm();
  // Central differences: the residual is smooth and six columns are cheap.
  for (int k = 0; k < 6; ++k) {
    Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
    const double h = k < 3 ? 1e-5 : 1e-6;
    d[k] = h;
    const Pose plus = Perturb(sensor_in_frame, d) * camera.camera_in_sensor;
    d[k] = -h;
    const Pose minus = Perturb(sensor_in_frame, d) * camera.camera_in_sensor;
    for (size_t i = 0; i < n; ++i)
      j.block<2, 1>(2 * i, k) =
          (Project(points[i], plus, camera, nullptr) - Project(points[i], minus, camera, nullptr)) / (2 * h);
  }
  const double dof = std::max(1.0, 2.0 * n - 6.0);
  const double sigma2 = std::max(ss / dof, min_pixel_sigma * min_pixel_sigma);
  if (rmse_px) *rmse_px = n ? std::sqrt(ss / n) : 0.0;
  Mat6 h = j.transpose() * j;
  h.diagonal().array() += 1e-9;
  return sigma2 * h.inverse();
}

CameraPose EstimateCameraPose(const ImageFeatures& query, const AnchoredFeatures& map, const PinholeCamera& camera,
                              const CameraPoseConfig& config) {
  return EstimateCameraPose(query, map, camera, MatchFeatures(query.descriptors, map.descriptors, config.match), config);
}

CameraPose EstimateCameraPose(const ImageFeatures& query, const AnchoredFeatures& map, const PinholeCamera& camera,
                              const std::vector<std::pair<int, int>>& matches, const CameraPoseConfig& config) {
  CameraPose out;
  out.matches = static_cast<int>(matches.size());
  if (out.matches < config.min_matches) {
    out.failure = "few_matches";
    return out;
  }
  std::vector<cv::Point3f> obj;
  std::vector<cv::Point2f> img;
  obj.reserve(matches.size());
  img.reserve(matches.size());
  for (auto [qi, mi] : matches) {
    const Eigen::Vector3f& p = map.points[mi];
    obj.emplace_back(p.x(), p.y(), p.z());
    img.emplace_back(query.keypoints[qi].x(), query.keypoints[qi].y());
  }
  cv::Mat k = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  cv::UsacParams usac;
  usac.threshold = config.reprojection_px;
  usac.confidence = config.confidence;
  usac.maxIterations = config.max_iterations;
  usac.score = cv::SCORE_METHOD_MAGSAC;
  usac.loMethod = cv::LOCAL_OPTIM_INNER_LO;
  usac.sampler = cv::SAMPLING_UNIFORM;
  usac.randomGeneratorState = 7;  // reproducible answers
  usac.isParallel = false;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(obj, img, k, cv::noArray(), rvec, tvec, inliers, usac);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || static_cast<int>(inliers.size()) < 6) {
    out.failure = "pnp_failed";
    return out;
  }
  std::vector<cv::Point3f> obj_in;
  std::vector<cv::Point2f> img_in;
  for (int i : inliers) {
    obj_in.push_back(obj[i]);
    img_in.push_back(img[i]);
  }
  try {
    cv::solvePnPRefineLM(obj_in, img_in, k, cv::noArray(), rvec, tvec);
  } catch (const cv::Exception&) {
  }
  cv::Mat rm;
  cv::Rodrigues(rvec, rm);
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  cv::cv2eigen(rm, r);
  cv::cv2eigen(tvec, t);
  if (!r.allFinite() || !t.allFinite()) {
    out.failure = "pnp_failed";
    return out;
  }
  Pose frame_to_camera = Pose::Identity();
  frame_to_camera.linear() = r;
  frame_to_camera.translation() = t;
  const Pose camera_in_frame = frame_to_camera.inverse();
  out.sensor_in_frame = camera_in_frame * camera.camera_in_sensor.inverse();

  // Inliers again at the refined pose, for the residual and the count.
  std::vector<Eigen::Vector3d> pts;
  std::vector<Eigen::Vector2d> pix;
  for (size_t m = 0; m < matches.size(); ++m) {
    const Eigen::Vector3d x = map.points[matches[m].second].cast<double>();
    const Eigen::Vector2d u = query.keypoints[matches[m].first].cast<double>();
    bool front = false;
    const Eigen::Vector2d p = Project(x, camera_in_frame, camera, &front);
    if (!front || (p - u).norm() > config.reprojection_px) continue;
    pts.push_back(x);
    pix.push_back(u);
    out.inlier_matches.push_back(matches[m]);
  }
  out.inliers = static_cast<int>(pts.size());
  if (out.inliers < 6) {
    out.failure = "pnp_failed";
    return out;
  }
  out.covariance = config.covariance_scale *
                   ReprojectionCovariance(pts, pix, camera, out.sensor_in_frame, config.min_pixel_sigma, &out.rmse_px);
  out.found = out.covariance.allFinite();
  if (!out.found) out.failure = "degenerate";
  return out;
}

std::string CameraPoseUnreliableReason(const CameraPose& p, const CameraReliabilityConfig& c) {
  if (!p.found) return p.failure.empty() ? "pnp_failed" : p.failure;
  if (p.inliers < c.min_inliers) return "few_inliers";
  if (p.inliers < c.min_inlier_ratio * p.matches) return "low_inlier_ratio";
  const double sxy = std::sqrt(std::max({p.covariance(0, 0), p.covariance(1, 1), p.covariance(2, 2)}));
  if (!(sxy <= c.max_position_sigma_m)) return "uncertain_position";
  const double srot = std::sqrt(std::max({p.covariance(3, 3), p.covariance(4, 4), p.covariance(5, 5)}));
  if (!(srot <= c.max_rotation_sigma_deg * M_PI / 180.0)) return "uncertain_rotation";
  return "";
}

}  // namespace cairn

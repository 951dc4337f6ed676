#include "registration/gicp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>

#include "geometry/voxel.h"

namespace cairn {
namespace {

Eigen::Matrix3f Skew(const Eigen::Vector3f& v) {
  Eigen::Matrix3f s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

// SO(3) exponential for the small update steps.
Eigen::Matrix3d ExpSo3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

}  // namespace

Eigen::Matrix3f PlaneCovariance(const Eigen::Vector3f& n) {
  // V diag(eps, 1, 1) V^T with n the first column of V.
  return Eigen::Matrix3f::Identity() - (1.f - kPlaneSpread) * n * n.transpose();
}

GicpCloud ThinGicpCloud(const PointCloud& cloud, const GicpConfig& config) {
  GicpCloud out;
  out.points = VoxelDownsample(cloud, config.voxel_m).xyz;
  out.tree = std::make_unique<KdTree3>(out.points);
  out.covariances.assign(out.points.size(), Eigen::Matrix3f::Identity());  // PlaneCovariance of a zero normal
  out.normals.assign(out.points.size(), Eigen::Vector3f::Zero());
  return out;
}

void EstimateSurface(GicpCloud* c, size_t i, const uint32_t* idx, size_t n) {
  Eigen::Vector3f mean = Eigen::Vector3f::Zero();
  for (size_t j = 0; j < n; ++j) mean += c->points[idx[j]];
  mean /= std::max<size_t>(n, 1);
  Eigen::Matrix3f cov = Eigen::Matrix3f::Zero();
  for (size_t j = 0; j < n; ++j) {
    const Eigen::Vector3f d = c->points[idx[j]] - mean;
    cov += d * d.transpose();
  }
  // Plane regularisation (GICP): keep the frame of the local surface and
  // replace its spread by (1, 1, eps), so every point acts as a small plane.
  if (n >= 3) {
    // The closed form in double: a fifth of the iterative solver's time,
    // and as exact for the smallest eigenvector of a flat neighbourhood.
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(cov.cast<double>());
    const Eigen::Vector3f normal = es.eigenvectors().col(0).cast<float>();
    c->normals[i] = normal.dot(c->points[i]) > 0.f ? -normal : normal;  // towards the sensor at the origin
  }
  c->covariances[i] = PlaneCovariance(c->normals[i]);  // as a stored cloud's (gicp_blob.h)
}

GicpCloud PrepareGicpCloud(const PointCloud& cloud, const GicpConfig& config) {
  GicpCloud out = ThinGicpCloud(cloud, config);
  const size_t k = static_cast<size_t>(config.covariance_neighbors);
  std::vector<uint32_t> idx(k);
  std::vector<float> d2(k);
  for (size_t i = 0; i < out.points.size(); ++i)
    EstimateSurface(&out, i, idx.data(), out.tree->Knn(out.points[i], k, idx.data(), d2.data()));
  return out;
}

GicpResult AlignGicp(const GicpCloud& src, const GicpCloud& tgt, const Pose& initial, const GicpConfig& config) {
  GicpResult res;
  res.pose = initial;
  if (src.points.empty() || tgt.points.empty()) return res;
  const float max_d2 = config.max_correspondence_m * config.max_correspondence_m;
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  const size_t stride =
      config.max_source_points > 0 ? std::max<size_t>(1, (src.points.size() + config.max_source_points - 1) /
                                                             config.max_source_points)
                                   : 1;
  for (int it = 0; it < config.max_iterations; ++it) {
    const Eigen::Matrix3f r = res.pose.linear().cast<float>();
    const Eigen::Vector3f t = res.pose.translation().cast<float>();
    Mat6 h = Mat6::Zero();
    Vec6 b = Vec6::Zero();
    double chi2 = 0;
    int used = 0;
    for (size_t i = 0; i < src.points.size(); i += stride) {
      const Eigen::Vector3f rp = r * src.points[i];
      const Eigen::Vector3f q = rp + t;
      uint32_t j;
      float d2;
      if (!tgt.tree->NearestWithin(q, max_d2, &j, &d2)) continue;
      const Eigen::Matrix3f c = tgt.covariances[j] + r * src.covariances[i] * r.transpose();
      const Eigen::Matrix3f omega = c.inverse();
      const Eigen::Vector3f e = tgt.points[j] - q;
      // Perturbation in the target frame at the pose's position:
      // R <- exp(w) R, t <- t + v, so dq/dw = -[R p]x and dq/dv = I.
      Eigen::Matrix<float, 3, 6> jac;
      jac.leftCols<3>() = Skew(rp);
      jac.rightCols<3>() = -Eigen::Matrix3f::Identity();
      const Eigen::Matrix<float, 6, 3> jto = jac.transpose() * omega;
      h += (jto * jac).cast<double>();
      b += (jto * e).cast<double>();
      chi2 += e.dot(omega * e);
      ++used;
    }
    res.iterations = it + 1;
    res.correspondences = used;
    res.hessian = h;
    res.residual_mean = used ? chi2 / used : 0;
    if (used < 6) break;
    const Vec6 delta = h.ldlt().solve(-b);
    if (!delta.allFinite()) break;
    res.pose.linear() = ExpSo3(delta.head<3>()) * res.pose.linear();
    res.pose.translation() += delta.tail<3>();
    if (delta.head<3>().norm() < config.min_step_rad && delta.tail<3>().norm() < config.min_step_m) {
      res.converged = true;
      break;
    }
  }
  // Fitness and RMSE at the final pose.
  const float fit2 = config.fitness_inlier_m * config.fitness_inlier_m;
  const Eigen::Isometry3f tf = res.pose.cast<float>();
  size_t inl = 0;
  double se = 0;
  for (const auto& p : src.points) {
    uint32_t j;
    float d2;
    if (!config.measure_rmse)
      inl += tgt.tree->AnyWithin(tf * p, fit2);
    else if (tgt.tree->NearestWithin(tf * p, fit2, &j, &d2))
      ++inl, se += d2;
  }
  res.fitness = static_cast<double>(inl) / src.points.size();
  res.rmse_m = inl ? std::sqrt(se / inl) : 0;
  return res;
}

Eigen::Matrix<double, 6, 6> CovarianceFromGicp(const GicpResult& r, double scale) {
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  // sigma^2 from the residual: each correspondence contributes 3 residual
  // dimensions; 6 are spent on the pose.
  const double dof = std::max(1.0, 3.0 * r.correspondences - 6.0);
  const double sigma2 = r.residual_mean * r.correspondences / dof;
  Mat6 h = r.hessian;
  h.diagonal().array() += 1e-9;  // guard degenerate directions
  const Mat6 cov_rt = sigma2 * scale * h.inverse();
  // Reorder [rot, trans] -> [x y z roll pitch yaw].
  Eigen::PermutationMatrix<6> perm;
  perm.indices() << 3, 4, 5, 0, 1, 2;
  Mat6 out;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) out(i, j) = cov_rt(perm.indices()[i], perm.indices()[j]);
  return out;
}

}  // namespace cairn

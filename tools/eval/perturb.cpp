#include "eval/perturb.h"

#include <random>

namespace cairn::eval {

std::vector<Perturbation> StandardPerturbations() {
  std::vector<Perturbation> out(6);
  out[1] = {"yaw30", 30, 5, 1.0, 0};
  out[2] = {"yaw180", 180, 5, 1.0, 0};
  out[3] = {"down50", 0, 0, 0.5, 0};
  out[4] = {"down80", 0, 0, 0.2, 0};
  out[5] = {"outliers256", 0, 0, 1.0, 256};
  return out;
}

Result<Perturbation> PerturbationByName(const std::string& name) {
  for (const auto& p : StandardPerturbations())
    if (p.name == name) return p;
  return MakeError("unknown perturbation '" + name + "' (clean, yaw30, yaw180, down50, down80, outliers256)");
}

Perturbed Perturb(const PointCloud& cloud, const Perturbation& p, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Perturbed out;
  const double d2r = M_PI / 180.0;
  const double yaw = p.max_yaw_deg * d2r * u(rng), roll = p.max_tilt_deg * d2r * u(rng),
               pitch = p.max_tilt_deg * d2r * u(rng);
  out.applied.linear() =
      (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::Matrix3f r = out.applied.linear().cast<float>();
  std::uniform_real_distribution<double> keep(0.0, 1.0);
  for (size_t i = 0; i < cloud.size(); ++i)
    if (p.keep_fraction >= 1.0 || keep(rng) < p.keep_fraction)
      out.cloud.push_back(r * cloud.xyz[i], cloud.intensity[i]);
  // Outliers "near structure": jittered copies of random points above the
  // lowest ground, within outlier_radius_m of a real surface.
  if (p.outliers > 0 && !out.cloud.empty()) {
    std::uniform_int_distribution<size_t> pick(0, out.cloud.size() - 1);
    for (int k = 0; k < p.outliers; ++k) {
      const Eigen::Vector3f base = out.cloud.xyz[pick(rng)];
      Eigen::Vector3f offset;
      do offset = Eigen::Vector3f(u(rng), u(rng), u(rng));
      while (offset.squaredNorm() > 1.f);
      out.cloud.push_back(base + offset * static_cast<float>(p.outlier_radius_m), static_cast<float>(keep(rng)));
    }
  }
  return out;
}

}  // namespace cairn::eval

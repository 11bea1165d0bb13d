#include "reference_sh.hpp"

#include <cmath>

namespace probe_rt {

std::array<double, 9> basis(const Eigen::Vector3d& d) {
  const double x = d.x(), y = d.y(), z = d.z();
  const double s0 = 0.5 * std::sqrt(1.0 / M_PI), s1 = std::sqrt(3.0 / (4.0 * M_PI));
  const double s2 = 0.5 * std::sqrt(15.0 / M_PI), s20 = 0.25 * std::sqrt(5.0 / M_PI);
  const double s22 = 0.25 * std::sqrt(15.0 / M_PI);
  return {s0, s1 * y, s1 * z, s1 * x, s2 * x * y, s2 * y * z, s20 * (3 * z * z - 1), s2 * x * z, s22 * (x * x - y * y)};
}

Sh9 project(const LatLongMap& map, const Eigen::Matrix3d& R_env_camera, int s) {
  const int w = map.rgb.cols, h = map.rgb.rows, nu = w * s, nv = h * s;
  const Eigen::Matrix3d R_camera_env = R_env_camera.transpose();
  Sh9 sh;
  sh.fill(Eigen::Vector3d::Zero());
  for (int j = 0; j < nv; ++j) {
    const double v = (j + 0.5) / nv;
    const double d_omega = (2 * M_PI / nu) * (std::cos(M_PI * j / nv) - std::cos(M_PI * (j + 1) / nv));
    for (int i = 0; i < nu; ++i) {
      const Eigen::Vector3d d = directionAt((i + 0.5) / nu, v);
      const Eigen::Vector3d L = lookup(map, d) * d_omega;
      const auto y = basis(R_camera_env * d);
      for (int k = 0; k < 9; ++k) sh[k] += y[k] * L;
    }
  }
  return sh;
}

Sh9 capSh(const Eigen::Vector3d& centre, double radius, const Eigen::Vector3d& radiance) {
  const double c = std::cos(radius);
  // int_c^1 P_l(x) dx for l = 0, 1, 2.
  const double band[3] = {1 - c, 0.5 * (1 - c * c), 0.5 * c * (1 - c * c)};
  const int l_of[9] = {0, 1, 1, 1, 2, 2, 2, 2, 2};
  const auto y = basis(centre.normalized());
  Sh9 sh;
  for (int k = 0; k < 9; ++k) sh[k] = 2 * M_PI * y[k] * band[l_of[k]] * radiance;
  return sh;
}

Sh9 constantSh(const Eigen::Vector3d& radiance) {
  Sh9 sh;
  sh.fill(Eigen::Vector3d::Zero());
  sh[0] = std::sqrt(4 * M_PI) * radiance;
  return sh;
}

Eigen::Vector3d evaluate(const Sh9& sh, const Eigen::Vector3d& d) {
  const auto y = basis(d);
  Eigen::Vector3d L = Eigen::Vector3d::Zero();
  for (int k = 0; k < 9; ++k) L += y[k] * sh[k];
  return L;
}

}  // namespace probe_rt

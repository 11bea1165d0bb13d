#include "marvis_lighting/spherical_harmonics.hpp"

#include <Eigen/Dense>

#include <cmath>

namespace marvis_lighting {

std::array<double, kShCount> shBasis(const Eigen::Vector3d& d) {
  const double x = d.x(), y = d.y(), z = d.z();
  return {kSh0,
          kSh1 * y,
          kSh1 * z,
          kSh1 * x,
          kSh2 * x * y,
          kSh2 * y * z,
          kSh20 * (3 * z * z - 1),
          kSh2 * x * z,
          kSh22 * (x * x - y * y)};
}

Eigen::Vector3d irradiance(const ShCoefficients& sh, const Eigen::Vector3d& n) {
  constexpr double c1 = 0.429043, c2 = 0.511664, c3 = 0.743125, c4 = 0.886227, c5 = 0.247708;
  const double x = n.x(), y = n.y(), z = n.z();
  const auto& L = sh.rgb;
  return c1 * L[8] * (x * x - y * y) + c3 * L[6] * z * z + c4 * L[0] - c5 * L[6] +
         2 * c1 * (L[4] * x * y + L[7] * x * z + L[5] * y * z) + 2 * c2 * (L[3] * x + L[1] * y + L[2] * z);
}

ShCoefficients rotated(const ShCoefficients& sh, const Eigen::Matrix3d& R_a_b) {
  // Each band is closed under rotation; matching the function at 9 generic directions
  // determines the rotated coefficients (a 9x9 linear solve).
  const double dirs[kShCount][3] = {{0.3, 0.5, 0.81},  {-0.7, 0.2, 0.68},   {0.1, -0.9, 0.42},
                                    {0.8, 0.55, -0.2}, {-0.4, -0.5, -0.77}, {0.95, -0.1, 0.3},
                                    {-0.2, 0.97, 0.1}, {0.05, 0.1, -0.99},  {-0.85, -0.45, 0.27}};
  Eigen::Matrix<double, kShCount, kShCount> Yb;
  Eigen::Matrix<double, kShCount, 3> f;
  for (int i = 0; i < kShCount; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(dirs[i][0], dirs[i][1], dirs[i][2]).normalized();
    const auto yb = shBasis(d), ya = shBasis(R_a_b * d);
    for (int j = 0; j < kShCount; ++j) Yb(i, j) = yb[j];
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    for (int j = 0; j < kShCount; ++j) v += ya[j] * sh.rgb[j];
    f.row(i) = v.transpose();
  }
  const Eigen::Matrix<double, kShCount, 3> c = Yb.fullPivLu().solve(f);
  ShCoefficients out;
  for (int j = 0; j < kShCount; ++j) out.rgb[j] = c.row(j).transpose();
  return out;
}

}  // namespace marvis_lighting

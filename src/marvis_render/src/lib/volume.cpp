#include "marvis_render/volume.hpp"

#include <algorithm>
#include <cmath>

namespace marvis_render {

Eigen::Affine3d Volume::indexToPhysical() const {
  Eigen::Affine3d t = Eigen::Affine3d::Identity();
  t.linear() = direction * spacing.asDiagonal();
  t.translation() = origin;
  return t;
}

float Volume::sample(const Eigen::Vector3d& index) const {
  const double x = std::clamp(index.x(), 0.0, double(size.x() - 1));
  const double y = std::clamp(index.y(), 0.0, double(size.y() - 1));
  const double z = std::clamp(index.z(), 0.0, double(size.z() - 1));
  const int i = std::min(int(x), size.x() - 2 < 0 ? 0 : size.x() - 2);
  const int j = std::min(int(y), size.y() - 2 < 0 ? 0 : size.y() - 2);
  const int k = std::min(int(z), size.z() - 2 < 0 ? 0 : size.z() - 2);
  const double fx = x - i, fy = y - j, fz = z - k;
  const int i1 = std::min(i + 1, size.x() - 1), j1 = std::min(j + 1, size.y() - 1),
            k1 = std::min(k + 1, size.z() - 1);
  const double c00 = at(i, j, k) * (1 - fx) + at(i1, j, k) * fx;
  const double c10 = at(i, j1, k) * (1 - fx) + at(i1, j1, k) * fx;
  const double c01 = at(i, j, k1) * (1 - fx) + at(i1, j, k1) * fx;
  const double c11 = at(i, j1, k1) * (1 - fx) + at(i1, j1, k1) * fx;
  const double c0 = c00 * (1 - fy) + c10 * fy;
  const double c1 = c01 * (1 - fy) + c11 * fy;
  return static_cast<float>(c0 * (1 - fz) + c1 * fz);
}

}  // namespace marvis_render

#include "marvis_render/volume.hpp"

#include <Eigen/SVD>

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
  const int i1 = std::min(i + 1, size.x() - 1), j1 = std::min(j + 1, size.y() - 1), k1 = std::min(k + 1, size.z() - 1);
  const double c00 = at(i, j, k) * (1 - fx) + at(i1, j, k) * fx;
  const double c10 = at(i, j1, k) * (1 - fx) + at(i1, j1, k) * fx;
  const double c01 = at(i, j, k1) * (1 - fx) + at(i1, j, k1) * fx;
  const double c11 = at(i, j1, k1) * (1 - fx) + at(i1, j1, k1) * fx;
  const double c0 = c00 * (1 - fy) + c10 * fy;
  const double c1 = c01 * (1 - fy) + c11 * fy;
  return static_cast<float>(c0 * (1 - fz) + c1 * fz);
}

PhysicalBox physicalBox(const Volume& volume, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Vector3d last = (volume.size - Eigen::Vector3i::Ones()).cwiseMax(0).cast<double>();
  const Eigen::Vector3d index_lo = lo.cwiseMax(0.0).cwiseMin(1.0).cwiseProduct(last);
  const Eigen::Vector3d index_hi = hi.cwiseMax(0.0).cwiseMin(1.0).cwiseProduct(last).cwiseMax(index_lo);
  const Eigen::Affine3d to_physical = volume.indexToPhysical();
  PhysicalBox box;
  box.centre_m = to_physical * (0.5 * (index_lo + index_hi)) * 1e-3;
  Eigen::Matrix3d axes;
  for (int a = 0; a < 3; ++a) {
    const Eigen::Vector3d edge = to_physical.linear().col(a);
    box.half_m[a] = 0.5 * edge.norm() * (index_hi[a] - index_lo[a]) * 1e-3;
    axes.col(a) = edge.normalized();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(axes, Eigen::ComputeFullU | Eigen::ComputeFullV);
  box.axes = svd.matrixU() * svd.matrixV().transpose();
  if (box.axes.determinant() < 0) box.axes.col(2) *= -1;  // a box is symmetric: flip an axis, not the box
  return box;
}

}  // namespace marvis_render

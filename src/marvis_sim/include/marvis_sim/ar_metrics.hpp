// Figures of the live AR benchmark (bench_ar), ROS-free: latency quantiles, the distance
// between two placements of a volume measured on skin points, and the mean of rigid poses.
#pragma once

#include <Eigen/Geometry>

#include <vector>

namespace marvis_sim {

struct Quantiles {
  double p50 = 0, p95 = 0, max = 0, mean = 0;
  std::size_t count = 0;
};
// Of the finite values (nearest rank); all zero when there are none.
Quantiles quantilesOf(std::vector<double> values);

// RMS (mm) of |a p - b p| over points p (metres): how far apart two placements put the skin.
double placementRmsMm(const std::vector<Eigen::Vector3d>& points, const Eigen::Affine3d& a, const Eigen::Affine3d& b);

// The rigid pose closest to all of them: the rotation that minimises the summed squared
// Frobenius distance (the polar factor of the summed rotations), the mean translation.
// Throws std::invalid_argument when there are none.
Eigen::Isometry3d meanPose(const std::vector<Eigen::Isometry3d>& poses);

// A rigid motion of `degrees` about a unit `axis` through `centre`, then `shift` (metres).
Eigen::Isometry3d perturbation(const Eigen::Vector3d& axis, double degrees, const Eigen::Vector3d& centre,
                               const Eigen::Vector3d& shift);

}  // namespace marvis_sim

#include "marvis_sim/ar_metrics.hpp"

#include "marvis_render/registration.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace marvis_sim {

Quantiles quantilesOf(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  Quantiles q;
  if (v.empty()) return q;
  std::sort(v.begin(), v.end());
  auto rank = [&](double p) {
    return v[std::min(v.size() - 1, std::size_t(std::ceil(p * double(v.size()))) - (p > 0))];
  };
  q.p50 = rank(0.5);
  q.p95 = rank(0.95);
  q.max = v.back();
  double sum = 0;
  for (double x : v) sum += x;
  q.mean = sum / double(v.size());
  q.count = v.size();
  return q;
}

double placementRmsMm(const std::vector<Eigen::Vector3d>& points, const Eigen::Affine3d& a, const Eigen::Affine3d& b) {
  if (points.empty()) return 0;
  double sum = 0;
  for (const auto& p : points) sum += (a * p - b * p).squaredNorm();
  return 1e3 * std::sqrt(sum / double(points.size()));
}

Eigen::Isometry3d meanPose(const std::vector<Eigen::Isometry3d>& poses) {
  if (poses.empty()) throw std::invalid_argument("meanPose: no poses");
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (const auto& p : poses) {
    sum += p.linear();
    t += p.translation();
  }
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = marvis_render::nearestRotation(sum);
  out.translation() = t / double(poses.size());
  return out;
}

Eigen::Isometry3d perturbation(const Eigen::Vector3d& axis, double degrees, const Eigen::Vector3d& centre,
                               const Eigen::Vector3d& shift) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  p.linear() = Eigen::AngleAxisd(degrees * M_PI / 180, axis.normalized()).toRotationMatrix();
  p.translation() = centre - p.linear() * centre + shift;
  return p;
}

}  // namespace marvis_sim

#include "marvis_sim/trajectory_metrics.hpp"

#include "marvis_render/registration.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace marvis_sim {

namespace {

void checkInputs(const Poses& est, const Poses& gt, const std::vector<bool>& valid) {
  if (est.size() != gt.size())
    throw std::invalid_argument("trajectory metrics: " + std::to_string(est.size()) + " estimated and " +
                                std::to_string(gt.size()) + " ground-truth poses (must be equal)");
  if (!valid.empty() && valid.size() != est.size())
    throw std::invalid_argument("trajectory metrics: " + std::to_string(valid.size()) + " validity flags for " +
                                std::to_string(est.size()) + " poses");
}

bool isValid(const std::vector<bool>& valid, std::size_t i) { return valid.empty() || valid[i]; }

// Position of the camera in a head frame, given the head's pose in the camera frame.
Eigen::Vector3d cameraInHead(const Eigen::Isometry3d& camera_from_head) {
  return camera_from_head.linear().transpose() * -camera_from_head.translation();
}

double rad2deg(double r) { return r * 180.0 / M_PI; }

}  // namespace

Eigen::Isometry3d alignHeadFrames(const Poses& camera_from_est, const Poses& camera_from_gt,
                                  const std::vector<bool>& valid) {
  checkInputs(camera_from_est, camera_from_gt, valid);
  std::vector<std::size_t> used;
  for (std::size_t i = 0; i < camera_from_est.size(); ++i)
    if (isValid(valid, i)) used.push_back(i);
  if (used.size() < 3)
    throw std::invalid_argument("trajectory alignment needs at least 3 valid frames, got " +
                                std::to_string(used.size()));
  Eigen::Matrix3Xd est(3, used.size()), gt(3, used.size());
  for (std::size_t c = 0; c < used.size(); ++c) {
    est.col(Eigen::Index(c)) = cameraInHead(camera_from_est[used[c]]);
    gt.col(Eigen::Index(c)) = cameraInHead(camera_from_gt[used[c]]);
  }
  Eigen::Isometry3d gt_from_est;
  gt_from_est.matrix() = Eigen::umeyama(est, gt, false);
  return gt_from_est;
}

Eigen::Isometry3d alignHeadFramesByPoses(const Poses& camera_from_est, const Poses& camera_from_gt,
                                         const std::vector<bool>& valid) {
  checkInputs(camera_from_est, camera_from_gt, valid);
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  std::size_t n = 0;
  for (std::size_t i = 0; i < camera_from_est.size(); ++i) {
    if (!isValid(valid, i)) continue;
    // R_gt_from_camera * R_est_from_camera^T = R_camera_from_gt^T * R_camera_from_est
    sum += camera_from_gt[i].linear().transpose() * camera_from_est[i].linear();
    ++n;
  }
  if (n < 3)
    throw std::invalid_argument("trajectory alignment needs at least 3 valid frames, got " + std::to_string(n));
  Eigen::Isometry3d gt_from_est = Eigen::Isometry3d::Identity();
  gt_from_est.linear() = marvis_render::nearestRotation(sum);
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < camera_from_est.size(); ++i)
    if (isValid(valid, i))
      t += cameraInHead(camera_from_gt[i]) - gt_from_est.linear() * cameraInHead(camera_from_est[i]);
  gt_from_est.translation() = t / double(n);
  return gt_from_est;
}

Eigen::Isometry3d alignHeadFramesAtHead(const Poses& camera_from_est, const Poses& camera_from_gt,
                                        const std::vector<bool>& valid) {
  // The rotation is the pose fit's (the same mean of R_gt^T R_est); only the translation differs.
  Eigen::Isometry3d gt_from_est = alignHeadFramesByPoses(camera_from_est, camera_from_gt, valid);
  Eigen::Vector3d origins = Eigen::Vector3d::Zero();
  std::size_t n = 0;
  for (std::size_t i = 0; i < camera_from_est.size(); ++i)
    if (isValid(valid, i)) {
      origins += (camera_from_gt[i].inverse() * camera_from_est[i]).translation();
      ++n;
    }
  gt_from_est.translation() = origins / double(n);
  return gt_from_est;
}

Eigen::Vector3d positionSpreadMm(const Poses& camera_from_est, const std::vector<bool>& valid) {
  checkInputs(camera_from_est, camera_from_est, valid);
  std::vector<Eigen::Vector3d> p;
  for (std::size_t i = 0; i < camera_from_est.size(); ++i)
    if (isValid(valid, i)) p.push_back(cameraInHead(camera_from_est[i]));
  if (p.empty()) return Eigen::Vector3d::Zero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& q : p) mean += q;
  mean /= double(p.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& q : p) cov += (q - mean) * (q - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov / double(p.size()));
  const Eigen::Vector3d ascending = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt() * 1000.0;
  return Eigen::Vector3d(ascending(2), ascending(1), ascending(0));
}

double ateRmseMm(const Poses& camera_from_est, const Poses& camera_from_gt, const Eigen::Isometry3d& gt_from_est,
                 const std::vector<bool>& valid) {
  checkInputs(camera_from_est, camera_from_gt, valid);
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < camera_from_est.size(); ++i) {
    if (!isValid(valid, i)) continue;
    sum += (cameraInHead(camera_from_gt[i]) - gt_from_est * cameraInHead(camera_from_est[i])).squaredNorm();
    ++n;
  }
  return n ? 1000.0 * std::sqrt(sum / n) : 0.0;
}

double rotationRmseDeg(const Poses& camera_from_est, const Poses& camera_from_gt, const Eigen::Isometry3d& gt_from_est,
                       const std::vector<bool>& valid) {
  checkInputs(camera_from_est, camera_from_gt, valid);
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < camera_from_est.size(); ++i) {
    if (!isValid(valid, i)) continue;
    const Eigen::Matrix3d residual =
        camera_from_gt[i].linear() * gt_from_est.linear() * camera_from_est[i].linear().transpose();
    const double angle = rad2deg(Eigen::AngleAxisd(residual).angle());
    sum += angle * angle;
    ++n;
  }
  return n ? std::sqrt(sum / n) : 0.0;
}

std::vector<double> overlayErrorsMm(const Poses& camera_from_est, const Poses& camera_from_gt,
                                    const Eigen::Isometry3d& gt_from_est,
                                    const std::vector<Eigen::Vector3d>& skin_points_head_gt,
                                    const std::vector<bool>& valid) {
  checkInputs(camera_from_est, camera_from_gt, valid);
  if (skin_points_head_gt.empty()) throw std::invalid_argument("overlay error: no skin points");
  const Eigen::Isometry3d est_from_gt = gt_from_est.inverse();
  std::vector<double> errors(camera_from_est.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = 0; i < camera_from_est.size(); ++i) {
    if (!isValid(valid, i)) continue;
    // Both placements are rigid, so the difference of the two maps is one affine map.
    const Eigen::Isometry3d by_est = camera_from_est[i] * est_from_gt;
    double sum = 0;
    for (const Eigen::Vector3d& p : skin_points_head_gt) sum += (camera_from_gt[i] * p - by_est * p).squaredNorm();
    errors[i] = 1000.0 * std::sqrt(sum / skin_points_head_gt.size());
  }
  return errors;
}

double rmsOf(const std::vector<double>& values) {
  double sum = 0;
  std::size_t n = 0;
  for (double v : values)
    if (std::isfinite(v)) {
      sum += v * v;
      ++n;
    }
  return n ? std::sqrt(sum / n) : 0.0;
}

double medianOf(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  if (values.size() % 2) return values[mid];
  return 0.5 * (values[mid] + *std::max_element(values.begin(), values.begin() + mid));
}

std::vector<Eigen::Vector3d> frontSkinPoints(const HeadModel& head, const marvis_render::Volume& scanned, int count) {
  if (count <= 0) throw std::invalid_argument("front skin points: count must be positive");
  if (scanned.size.minCoeff() < 2) throw std::invalid_argument("front skin points: scanned volume is empty");
  // head frame (m) -> physical (mm) -> index of the scanned volume
  Eigen::Affine3d m_to_mm = Eigen::Affine3d::Identity();
  m_to_mm.linear() *= 1000.0;
  const Eigen::Affine3d index_from_head =
      scanned.indexToPhysical().inverse() * m_to_mm * head.headFromVolume().inverse();
  const Eigen::Vector3d last_index = (scanned.size.cast<double>().array() - 1.0).matrix();

  const Eigen::AlignedBox3d& box = head.skinBounds();
  const Eigen::Vector3d centre = box.center();
  const double radius = 0.5 * box.diagonal().norm() + 0.05;
  const double golden_angle = M_PI * (3.0 - std::sqrt(5.0));
  std::vector<Eigen::Vector3d> points;
  points.reserve(std::size_t(count));
  for (int k = 0; k < count; ++k) {
    // x uniform in (0, 1) spreads the directions evenly over the anterior half-sphere.
    const double x = (k + 0.5) / count, r = std::sqrt(1.0 - x * x), phi = k * golden_angle;
    const Eigen::Vector3d d(x, r * std::cos(phi), r * std::sin(phi));
    double t;
    Eigen::Vector3d normal;
    if (!head.intersect(centre + radius * d, -d, 0.0, 2.0 * radius, t, normal)) continue;
    const Eigen::Vector3d p = centre + radius * d - t * d;
    const Eigen::Vector3d index = index_from_head * p;
    if ((index.array() < 0.0).any() || (index.array() > last_index.array()).any()) continue;
    points.push_back(p);
  }
  return points;
}

SurfaceError surfaceErrorMm(const HeadModel& head, const std::vector<Eigen::Vector3d>& points_head_gt,
                            const std::vector<Eigen::Vector3d>& normals_head_gt, double max_distance_mm) {
  if (points_head_gt.size() != normals_head_gt.size())
    throw std::invalid_argument("surface error: " + std::to_string(points_head_gt.size()) + " points but " +
                                std::to_string(normals_head_gt.size()) + " normals");
  if (!(max_distance_mm > 0)) throw std::invalid_argument("surface error: max distance must be positive");
  const double max_m = max_distance_mm / 1000.0;
  SurfaceError out;
  std::vector<double> distances;
  distances.reserve(points_head_gt.size());
  for (std::size_t i = 0; i < points_head_gt.size(); ++i) {
    const Eigen::Vector3d& p = points_head_gt[i];
    const double len = normals_head_gt[i].norm();
    if (!(len > 0) || !p.allFinite()) {
      ++out.missed;
      continue;
    }
    const Eigen::Vector3d n = normals_head_gt[i] / len;
    double best = std::numeric_limits<double>::infinity(), t;
    Eigen::Vector3d hit_normal;
    if (head.intersect(p, n, 0.0, max_m, t, hit_normal)) best = t;
    if (head.intersect(p, -n, 0.0, std::min(best, max_m), t, hit_normal)) best = std::min(best, t);
    if (std::isfinite(best))
      distances.push_back(1000.0 * best);
    else
      ++out.missed;
  }
  out.measured = distances.size();
  out.rms_mm = rmsOf(distances);
  out.median_mm = distances.empty() ? 0.0 : medianOf(distances);
  return out;
}

}  // namespace marvis_sim

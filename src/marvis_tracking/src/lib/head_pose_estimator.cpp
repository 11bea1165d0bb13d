#include "marvis_tracking/head_pose_estimator.hpp"

#include "normal_equations.hpp"
#include "marvis_msgs/pinhole_camera.h"
#include "marvis_tracking/model_support.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

namespace marvis_tracking {

namespace {

using Vec3 = Eigen::Vector3f;
using marvis::PinholeCameraf;
constexpr float kPi = 3.14159265358979f;

bool finite(const Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

struct OrientedCloud {
  std::vector<Vec3> points, normals;
  std::size_t size() const { return points.size(); }
};

// One point and unit normal per occupied voxel (the means), so that the density no longer
// depends on the distance to the camera or the mesh's tessellation. Voxels whose normals
// disagree strongly (thin parts, folds) are dropped.
OrientedCloud voxelSample(const OrientedCloud& in, float voxel) {
  struct Item {
    std::uint64_t key;
    std::uint32_t index;
    bool operator<(const Item& o) const { return key < o.key; }
  };
  constexpr std::int64_t kOffset = 1 << 20, kMask = (1 << 21) - 1;
  std::vector<Item> items(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    const Vec3& p = in.points[i];
    auto axis = [&](float c) { return std::uint64_t((std::int64_t(std::floor(c / voxel)) + kOffset) & kMask); };
    items[i] = {(axis(p.x()) << 42) | (axis(p.y()) << 21) | axis(p.z()), std::uint32_t(i)};
  }
  std::sort(items.begin(), items.end());
  OrientedCloud out;
  for (std::size_t begin = 0; begin < items.size();) {
    std::size_t end = begin;
    Vec3 p = Vec3::Zero(), n = Vec3::Zero();
    for (; end < items.size() && items[end].key == items[begin].key; ++end) {
      p += in.points[items[end].index];
      n += in.normals[items[end].index];
    }
    const float count = float(end - begin), norm = n.norm();
    if (norm > 0.5f * count) {
      out.points.push_back(p / count);
      out.normals.push_back(n / norm);
    }
    begin = end;
  }
  return out;
}

// At most `limit` points, evenly spread over the cloud's (voxel-sorted) order.
OrientedCloud evenSubset(OrientedCloud cloud, int limit) {
  if (int(cloud.size()) <= limit) return cloud;
  OrientedCloud out;
  for (int i = 0; i < limit; ++i) {
    const std::size_t k = std::size_t(i) * cloud.size() / std::size_t(limit);
    out.points.push_back(cloud.points[k]);
    out.normals.push_back(cloud.normals[k]);
  }
  return out;
}

// Rotation that takes the unit normal n to +x: the local frame of a reference point.
Eigen::Matrix3f alignToX(const Vec3& n) {
  return Eigen::Quaternionf::FromTwoVectors(n, Vec3::UnitX()).toRotationMatrix();
}

// Angle about x that brings the partner point into the half plane y > 0, z = 0 of the
// reference's local frame, coded in 8 bits (256 steps of 1.4 deg).
std::uint32_t alphaCode(const Eigen::Matrix3f& R_ref, const Vec3& p_ref, const Vec3& p_other) {
  const Vec3 v = R_ref * (p_other - p_ref);
  const float alpha = std::atan2(-v.z(), v.y());  // (-pi, pi]
  return std::uint32_t(int(std::floor((alpha + kPi) * (256.0f / (2 * kPi))))) & 255u;
}

// The four features of Drost et al. in bin units: distance, angle(n1, d), angle(n2, d), angle(n1, n2).
struct FeatureQuantiser {
  float distance_step = 0.008f, angle_step = 0.2f, max_distance = 0.3f, min_distance = 0.004f;
  int distance_bins = 1, angle_bins = 1;

  bool coordinates(const Vec3& p1, const Vec3& n1, const Vec3& p2, const Vec3& n2, float f[4]) const {
    const Vec3 d = p2 - p1;
    const float len = d.norm();
    if (len < min_distance || len > max_distance) return false;
    const Vec3 u = d / len;
    auto angle = [](float c) { return std::acos(std::clamp(c, -1.0f, 1.0f)); };
    f[0] = len / distance_step;
    f[1] = angle(n1.dot(u)) / angle_step;
    f[2] = angle(n2.dot(u)) / angle_step;
    f[3] = angle(n1.dot(n2)) / angle_step;
    return true;
  }
  int bins(int dim) const { return dim == 0 ? distance_bins : angle_bins; }
  int bin(int dim, float f) const { return std::clamp(int(f), 0, bins(dim) - 1); }
  int key(const int b[4]) const { return ((b[0] * angle_bins + b[1]) * angle_bins + b[2]) * angle_bins + b[3]; }
  int keyCount() const { return distance_bins * angle_bins * angle_bins * angle_bins; }
};

// Index of the nearest model sample for every cell of a grid around the model (-1 beyond
// the reach): O(1) correspondences for ICP and verification.
struct NearestGrid {
  Vec3 origin = Vec3::Zero();
  float cell = 0.003f;
  int nx = 0, ny = 0, nz = 0;
  std::vector<std::int32_t> nearest;

  int at(const Vec3& x) const {
    const Vec3 g = (x - origin) / cell;
    const int i = int(std::floor(g.x())), j = int(std::floor(g.y())), k = int(std::floor(g.z()));
    if (i < 0 || j < 0 || k < 0 || i >= nx || j >= ny || k >= nz) return -1;
    return nearest[(std::size_t(k) * ny + j) * nx + i];
  }
};

NearestGrid buildNearestGrid(const std::vector<Vec3>& points, float cell, float reach) {
  NearestGrid g;
  g.cell = cell;
  Eigen::AlignedBox3f box;
  for (const Vec3& p : points) box.extend(p);
  g.origin = box.min() - Vec3::Constant(reach);
  const Vec3 extent = box.sizes() + Vec3::Constant(2 * reach);
  g.nx = int(std::ceil(extent.x() / cell)) + 1;
  g.ny = int(std::ceil(extent.y() / cell)) + 1;
  g.nz = int(std::ceil(extent.z() / cell)) + 1;
  const std::size_t cells = std::size_t(g.nx) * g.ny * g.nz;
  g.nearest.assign(cells, -1);
  std::vector<float> best(cells, reach * reach);
  const int r = int(std::ceil(reach / cell));
  for (std::size_t s = 0; s < points.size(); ++s) {
    const Vec3 c = (points[s] - g.origin) / cell;
    const int ci = int(c.x()), cj = int(c.y()), ck = int(c.z());
    for (int k = std::max(0, ck - r); k <= std::min(g.nz - 1, ck + r); ++k)
      for (int j = std::max(0, cj - r); j <= std::min(g.ny - 1, cj + r); ++j) {
        const float dz = (k + 0.5f - c.z()) * cell, dy = (j + 0.5f - c.y()) * cell, dzy = dz * dz + dy * dy;
        std::size_t idx = (std::size_t(k) * g.ny + j) * g.nx;
        for (int i = std::max(0, ci - r); i <= std::min(g.nx - 1, ci + r); ++i) {
          const float dx = (i + 0.5f - c.x()) * cell, d2 = dzy + dx * dx;
          if (d2 < best[idx + i]) {
            best[idx + i] = d2;
            g.nearest[idx + i] = std::int32_t(s);
          }
        }
      }
  }
  return g;
}

struct Hypothesis {
  int votes = 0;
  Eigen::Isometry3f camera_from_model = Eigen::Isometry3f::Identity();
};

float rotationAngle(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b) {
  const float c = ((a.transpose() * b).trace() - 1.0f) * 0.5f;
  return std::acos(std::clamp(c, -1.0f, 1.0f));
}

Eigen::Isometry3f orthonormalized(const Eigen::Isometry3f& T) {
  Eigen::Isometry3f out = T;
  out.linear() = Eigen::Quaternionf(T.linear()).normalized().toRotationMatrix();
  return out;
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("HeadPoseEstimator: " + what);
}

}  // namespace

namespace head_pose {

struct Model {
  // Voting samples and their local frames.
  OrientedCloud samples;
  std::vector<Eigen::Matrix3f> sample_frames;
  FeatureQuantiser quantiser;
  int alpha_bins = 30;
  // Point-pair table: entries of key k are table[start[k] .. start[k+1]), each
  // (model sample index << 8 | alpha code).
  std::vector<std::uint32_t> start, table;
  // Dense samples for ICP and verification.
  OrientedCloud dense;
  NearestGrid grid;
  Vec3 centre = Vec3::Zero();
};

}  // namespace head_pose

HeadPoseEstimator::HeadPoseEstimator(const HeadPoseEstimatorParams& p) : params_(p) {
  require(p.sample_step > 0.001f && p.sample_step < 0.1f, "sample_step must be in (1 mm, 10 cm)");
  require(p.angle_step_deg >= 2 && p.angle_step_deg <= 45, "angle_step_deg must be in [2, 45]");
  require(p.spread_margin >= 0 && p.spread_margin < 0.5f, "spread_margin must be in [0, 0.5)");
  require(p.reference_stride >= 1, "reference_stride must be at least 1");
  require(p.max_pair_distance >= 0, "max_pair_distance must not be negative");
  require(p.peaks_per_reference >= 1 && p.peaks_per_reference <= 8, "peaks_per_reference must be in [1, 8]");
  require(p.cluster_angle_deg > 0 && p.cluster_distance > 0, "cluster thresholds must be positive");
  require(p.clusters_verified >= 1, "clusters_verified must be at least 1");
  require(p.verify_step > 0.0005f && p.grid_cell > 0.0005f && p.grid_reach >= p.grid_cell,
          "verify_step and grid_cell must exceed 0.5 mm and grid_reach must be at least grid_cell");
  require(p.icp_iterations >= 0 && p.fine_icp_iterations >= 0 && p.icp_start_distance > 0 && p.coarse_points >= 12,
          "ICP iterations must not be negative, icp_start_distance positive and coarse_points at least 12");
  require(p.inlier_distance > 0 && p.inlier_normal_deg > 0 && p.inlier_normal_deg <= 90,
          "inlier_distance must be positive and inlier_normal_deg in (0, 90]");
  require(p.min_inlier_ratio >= 0 && p.min_inlier_ratio <= 1, "min_inlier_ratio must be in [0, 1]");
  require(p.max_bin_entries >= 1, "max_bin_entries must be at least 1");
  require(p.max_references >= 1 && p.max_scene_samples >= 10 && p.max_live_points >= p.min_inliers,
          "max_references must be positive, max_scene_samples at least 10, max_live_points at least min_inliers");
  require(p.roi_scale >= 1 && p.roi_scale <= 4, "roi_scale must be in [1, 4]");
  require(p.roi_confirm_ratio >= 0 && p.roi_confirm_ratio <= 1, "roi_confirm_ratio must be in [0, 1]");
  require(p.support_tolerance > 0 && p.min_model_support >= 0 && p.min_model_support <= 1,
          "support_tolerance must be positive and min_model_support in [0, 1]");
  require(p.min_inliers >= 3 && p.threads >= 0, "min_inliers must be at least 3 and threads not negative");
}

HeadPoseEstimator::~HeadPoseEstimator() = default;
HeadPoseEstimator::HeadPoseEstimator(HeadPoseEstimator&&) noexcept = default;
HeadPoseEstimator& HeadPoseEstimator::operator=(HeadPoseEstimator&&) noexcept = default;

bool HeadPoseEstimator::trained() const { return model_ != nullptr; }
std::size_t HeadPoseEstimator::modelSampleCount() const { return model_ ? model_->samples.size() : 0; }
Eigen::Vector3f HeadPoseEstimator::modelCentre() const {
  if (!model_) throw std::logic_error("HeadPoseEstimator::modelCentre: train() was not called");
  return model_->centre;
}

void HeadPoseEstimator::train(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals) {
  require(points.size() == normals.size(),
          "train: " + std::to_string(points.size()) + " points but " + std::to_string(normals.size()) + " normals");
  require(points.size() >= 100, "train: the model needs at least 100 points, got " + std::to_string(points.size()));
  OrientedCloud in{points, normals};
  for (std::size_t i = 0; i < in.size(); ++i) {
    require(finite(in.points[i]) && finite(in.normals[i]),
            "train: point or normal " + std::to_string(i) + " is not finite");
    const float len = in.normals[i].norm();
    require(len > 0.5f && len < 1.5f, "train: normal " + std::to_string(i) + " is not a unit vector");
    in.normals[i] /= len;
  }
  const HeadPoseEstimatorParams& p = params_;
  auto m = std::make_unique<head_pose::Model>();
  m->dense = voxelSample(in, p.grid_cell);
  m->samples = voxelSample(in, p.sample_step);
  require(m->samples.size() >= 20, "train: the model is too small: " + std::to_string(m->samples.size()) +
                                       " samples at sample_step (a head has hundreds)");
  require(m->samples.size() < (1u << 24), "train: too many model samples; increase sample_step");
  Eigen::AlignedBox3f box;
  for (const Vec3& q : m->dense.points) box.extend(q);
  require(box.sizes().norm() < 1.0f,
          "train: the model spans " + std::to_string(box.sizes().norm()) + " m; a head in metres spans well under 1 m");
  for (const Vec3& q : m->dense.points) m->centre += q;
  m->centre /= float(m->dense.size());
  m->grid = buildNearestGrid(m->dense.points, p.grid_cell, p.grid_reach);

  float diameter = 0;
  for (std::size_t i = 0; i < m->samples.size(); ++i)
    for (std::size_t j = i + 1; j < m->samples.size(); ++j)
      diameter = std::max(diameter, (m->samples.points[i] - m->samples.points[j]).squaredNorm());
  diameter = std::sqrt(diameter);

  FeatureQuantiser& q = m->quantiser;
  q.distance_step = p.sample_step;
  q.min_distance = 0.5f * p.sample_step;
  q.max_distance = p.max_pair_distance > 0 ? p.max_pair_distance : diameter;
  q.angle_step = p.angle_step_deg * kPi / 180.0f;
  q.distance_bins = int(std::ceil(q.max_distance / q.distance_step)) + 1;
  q.angle_bins = int(std::ceil(kPi / q.angle_step));
  m->alpha_bins = int(std::lround(360.0f / p.angle_step_deg));

  const std::size_t n = m->samples.size();
  m->sample_frames.resize(n);
  for (std::size_t i = 0; i < n; ++i) m->sample_frames[i] = alignToX(m->samples.normals[i]);

  // Counting sort of all ordered pairs by feature key.
  std::vector<std::uint32_t> keys;
  std::vector<std::uint32_t> values;
  keys.reserve(n * n);
  values.reserve(n * n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      float f[4];
      if (!q.coordinates(m->samples.points[i], m->samples.normals[i], m->samples.points[j], m->samples.normals[j], f))
        continue;
      const int b[4] = {q.bin(0, f[0]), q.bin(1, f[1]), q.bin(2, f[2]), q.bin(3, f[3])};
      keys.push_back(std::uint32_t(q.key(b)));
      values.push_back((std::uint32_t(i) << 8) |
                       alphaCode(m->sample_frames[i], m->samples.points[i], m->samples.points[j]));
    }
  // Features shared by very many pairs (the smooth, sphere-like parts of a head) say little
  // about the pose and would dominate the time: such bins keep an even subset of their pairs.
  std::vector<std::uint32_t> count(std::size_t(q.keyCount()), 0);
  for (std::uint32_t k : keys) ++count[k];
  m->start.assign(std::size_t(q.keyCount()) + 1, 0);
  for (std::size_t k = 0; k < count.size(); ++k)
    m->start[k + 1] = m->start[k] + std::min<std::uint32_t>(count[k], std::uint32_t(p.max_bin_entries));
  m->table.resize(m->start.back());
  std::vector<std::uint32_t> seen(count.size(), 0), fill(m->start.begin(), m->start.end() - 1);
  for (std::size_t e = 0; e < keys.size(); ++e) {
    const std::uint32_t k = keys[e], kept = m->start[k + 1] - m->start[k];
    // Entry number seen[k] of count[k] is kept when it crosses one of `kept` even steps.
    if ((std::uint64_t(seen[k]) * kept) / count[k] != (std::uint64_t(seen[k] + 1) * kept) / count[k])
      m->table[fill[k]++] = values[e];
    ++seen[k];
  }
  model_ = std::move(m);
}

namespace {

// Live points (camera frame) of the maps inside roi, NaN-free.
OrientedCloud gatherLive(const cv::Mat& vertices, const cv::Mat& normals, const cv::Rect& roi) {
  OrientedCloud out;
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const cv::Vec3f* v = vertices.ptr<cv::Vec3f>(y);
    const cv::Vec3f* nr = normals.ptr<cv::Vec3f>(y);
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const Vec3 p(v[x][0], v[x][1], v[x][2]), n(nr[x][0], nr[x][1], nr[x][2]);
      if (!finite(p) || !finite(n) || p.z() <= 0) continue;
      const float len = n.norm();
      if (len < 0.5f) continue;
      out.points.push_back(p);
      out.normals.push_back(n / len);
    }
  }
  return out;
}

// Live inliers of the model posed by model_from_camera.
int countInliers(const OrientedCloud& live, const OrientedCloud& dense, const NearestGrid& grid,
                 const Eigen::Isometry3f& model_from_camera, float distance, float point_distance, float cos_normal) {
  int inliers = 0;
  for (std::size_t i = 0; i < live.size(); ++i) {
    const Vec3 x = model_from_camera * live.points[i];
    const int s = grid.at(x);
    if (s < 0) continue;
    const Vec3 d = x - dense.points[s];
    const Vec3& nq = dense.normals[s];
    if (std::abs(nq.dot(d)) < distance && d.norm() < point_distance &&
        nq.dot(model_from_camera.linear() * live.normals[i]) > cos_normal)
      ++inliers;
  }
  return inliers;
}

// Point-to-plane ICP of the live points onto the model (the tracker's normal equations,
// normal_equations.hpp), the correspondence gate shrinking geometrically from start_gate to
// end_gate.
Eigen::Isometry3f refineIcp(const OrientedCloud& live, const OrientedCloud& dense, const NearestGrid& grid,
                            Eigen::Isometry3f model_from_camera, int iterations, float start_gate, float end_gate,
                            float cell) {
  const float cos_gate = std::cos(45.0f * kPi / 180.0f);
  for (int it = 0; it < iterations; ++it) {
    const float gate =
        iterations > 1 ? start_gate * std::pow(end_gate / start_gate, float(it) / float(iterations - 1)) : end_gate;
    NormalEquations eq;
    for (std::size_t i = 0; i < live.size(); ++i) {
      const Vec3 x = model_from_camera * live.points[i];
      const int s = grid.at(x);
      if (s < 0) continue;
      const Vec3 d = x - dense.points[s];
      const Vec3& nq = dense.normals[s];
      const float r = nq.dot(d);
      if (std::abs(r) > gate || d.norm() > gate + cell ||
          nq.dot(model_from_camera.linear() * live.normals[i]) < cos_gate)
        continue;
      const Vec3 lever = x.cross(nq);  // rotation about the model's origin
      const float J[6] = {lever.x(), lever.y(), lever.z(), nq.x(), nq.y(), nq.z()};
      eq.add(J, r);
    }
    if (eq.count < 12) break;
    const std::optional<Eigen::Matrix<double, 6, 1>> delta = eq.step();
    if (!delta) break;
    const Eigen::Vector3f w = delta->head<3>().cast<float>();
    Eigen::Isometry3f step = Eigen::Isometry3f::Identity();
    if (w.norm() > 0) step.linear() = Eigen::AngleAxisf(w.norm(), w.normalized()).toRotationMatrix();
    step.translation() = delta->tail<3>().cast<float>();
    model_from_camera = orthonormalized(step * model_from_camera);
    if (w.norm() < 1e-4f && delta->tail<3>().norm() < 1e-5) break;
  }
  return model_from_camera;
}

// The pinhole that made a vertex map (u = fx x / z + cx, v = fy y / z + cy), fitted by least
// squares to a grid of its valid pixels: the estimator needs no intrinsics of its own. Not
// valid() when the map has too few points.
PinholeCameraf fitProjection(const cv::Mat& vertices) {
  double n = 0, sa = 0, saa = 0, su = 0, sau = 0, sb = 0, sbb = 0, sv = 0, sbv = 0;
  for (int y = 0; y < vertices.rows; y += 4) {
    const cv::Vec3f* row = vertices.ptr<cv::Vec3f>(y);
    for (int x = 0; x < vertices.cols; x += 4) {
      const cv::Vec3f& p = row[x];
      if (!(p[2] > 0) || !std::isfinite(p[0]) || !std::isfinite(p[1])) continue;
      const double a = p[0] / p[2], b = p[1] / p[2];
      n += 1, sa += a, saa += a * a, su += x, sau += a * x, sb += b, sbb += b * b, sv += y, sbv += b * y;
    }
  }
  PinholeCameraf P{vertices.cols, vertices.rows};
  const double va = saa - sa * sa / std::max(n, 1.0), vb = sbb - sb * sb / std::max(n, 1.0);
  if (n < 10 || va < 1e-6 || vb < 1e-6) return P;
  P.fx = float((sau - sa * su / n) / va);
  P.cx = float((su - P.fx * sa) / n);
  P.fy = float((sbv - sb * sv / n) / vb);
  P.cy = float((sv - P.fy * sb) / n);
  if (!std::isfinite(P.cx) || !std::isfinite(P.cy)) P.fx = P.fy = 0;  // not valid()
  return P;
}

// Share of the posed model's samples that the camera should see (facing it, in the image, not
// hidden behind something nearer) which the live map does show at their depth: a ball matched
// to the crown, a wall matched to the forehead score low.
float modelSupport(const OrientedCloud& samples, const Eigen::Isometry3f& camera_from_model, const cv::Mat& vertices,
                   const cv::Rect& roi, const PinholeCameraf& P, float tolerance) {
  if (!P.valid()) return 1.0f;
  ModelSupportParams params;
  params.tolerance = tolerance;
  params.min_z = 0.05f;
  params.min_cos = 0.3f;
  const ModelSupport s = countModelSupport(
      samples.points, samples.normals, camera_from_model, roi, params,
      [&](const Vec3& p) {
        return cv::Point(int(std::lround(P.fx * p.x() / p.z() + P.cx)), int(std::lround(P.fy * p.y() / p.z() + P.cy)));
      },
      [&](int u, int v) { return vertices.ptr<cv::Vec3f>(v)[u][2]; });
  return s.ratio(false, 20);
}

}  // namespace

std::optional<HeadPoseEstimate> HeadPoseEstimator::estimate(const cv::Mat& vertices, const cv::Mat& normals,
                                                            const cv::Rect& roi_in) const {
  const auto t0 = std::chrono::steady_clock::now();
  if (!model_) throw std::logic_error("HeadPoseEstimator::estimate: train() was not called");
  require(vertices.type() == CV_32FC3 && normals.type() == CV_32FC3,
          "estimate: vertex and normal maps must be CV_32FC3");
  require(vertices.size() == normals.size() && !vertices.empty(),
          "estimate: vertex and normal maps differ in size or are empty");
  const cv::Rect image(0, 0, vertices.cols, vertices.rows);
  require(roi_in.area() <= 0 || (roi_in & image).area() > 0, "estimate: roi does not overlap the image");
  std::optional<HeadPoseEstimate> e;
  if (roi_in.area() > 0) {
    // A face box covers eyes to mouth: grown about its centre it takes in forehead and cheeks.
    const float w = roi_in.width * params_.roi_scale, h = roi_in.height * params_.roi_scale;
    const cv::Rect grown(int(std::lround(roi_in.x + 0.5f * roi_in.width - 0.5f * w)),
                         int(std::lround(roi_in.y + 0.5f * roi_in.height - 0.5f * h)), int(std::lround(w)),
                         int(std::lround(h)));
    e = estimateIn(vertices, normals, (grown & image).area() > 0 ? (grown & image) : (roi_in & image));
    if (params_.roi_fallback && (!e || e->inlier_ratio < params_.roi_confirm_ratio)) {
      // Nothing, or a weak answer (a box beside the face): let the whole image vote too.
      auto whole = estimateIn(vertices, normals, image);
      if (whole && (!e || whole->inlier_ratio * whole->model_support > e->inlier_ratio * e->model_support)) e = whole;
    }
  } else {
    e = estimateIn(vertices, normals, image);
  }
  if (e) e->ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return e;
}

namespace head_pose {

// Voting: every reference point of the scene votes, over the point-pair table, for (model
// sample, rotation about its normal) cells of its own accumulator; its best cells become pose
// hypotheses.
std::vector<Hypothesis> vote(const Model& m, const HeadPoseEstimatorParams& p, const OrientedCloud& scene) {
  const FeatureQuantiser& q = m.quantiser;
  const int alpha_bins = m.alpha_bins, peaks = p.peaks_per_reference;
  const std::size_t n_model = m.samples.size();
  std::vector<int> references;
  const std::size_t stride = std::max<std::size_t>(
      std::size_t(p.reference_stride), (scene.size() + p.max_references - 1) / std::size_t(p.max_references));
  for (std::size_t r = 0; r < scene.size(); r += stride) references.push_back(int(r));
  std::vector<Hypothesis> hypotheses(references.size() * std::size_t(peaks));
  const int threads = p.threads > 0 ? p.threads : omp_get_max_threads();
#pragma omp parallel num_threads(threads)
  {
    std::vector<std::uint16_t> acc(n_model * std::size_t(alpha_bins));
#pragma omp for schedule(dynamic, 4)
    for (int ri = 0; ri < int(references.size()); ++ri) {
      const int r = references[ri];
      const Vec3& sr = scene.points[r];
      const Vec3& nr = scene.normals[r];
      const Eigen::Matrix3f Rs = alignToX(nr);
      std::fill(acc.begin(), acc.end(), 0);
      for (std::size_t i = 0; i < scene.size(); ++i) {
        if (int(i) == r) continue;
        float f[4];
        if (!q.coordinates(sr, nr, scene.points[i], scene.normals[i], f)) continue;
        const std::uint32_t alpha_s = alphaCode(Rs, sr, scene.points[i]);
        // The bin of each feature and, near a bin edge, its neighbour (vote spreading).
        int choice[4][2], choices[4];
        for (int d = 0; d < 4; ++d) {
          const int b = q.bin(d, f[d]);
          const float frac = f[d] - float(b);
          choice[d][0] = b;
          choices[d] = 1;
          if (frac < p.spread_margin && b > 0)
            choice[d][choices[d]++] = b - 1;
          else if (frac > 1 - p.spread_margin && b + 1 < q.bins(d))
            choice[d][choices[d]++] = b + 1;
        }
        for (int a = 0; a < choices[0]; ++a)
          for (int b = 0; b < choices[1]; ++b)
            for (int c = 0; c < choices[2]; ++c)
              for (int d = 0; d < choices[3]; ++d) {
                const int bins[4] = {choice[0][a], choice[1][b], choice[2][c], choice[3][d]};
                const int key = q.key(bins);
                for (std::uint32_t e = m.start[key]; e < m.start[key + 1]; ++e) {
                  const std::uint32_t entry = m.table[e];
                  const std::uint32_t alpha = ((entry & 255u) - alpha_s) & 255u;
                  std::uint16_t& cell = acc[std::size_t(entry >> 8) * alpha_bins + ((alpha * alpha_bins) >> 8)];
                  if (cell < 65535) ++cell;
                }
              }
      }
      // The best cells become pose hypotheses.
      Hypothesis* out = &hypotheses[std::size_t(ri) * peaks];
      std::vector<std::pair<int, int>> best(peaks, {0, -1});  // (votes, cell)
      for (std::size_t c = 0; c < acc.size(); ++c) {
        if (acc[c] <= best.back().first) continue;
        best.back() = {acc[c], int(c)};
        for (int k = peaks - 1; k > 0 && best[k].first > best[k - 1].first; --k) std::swap(best[k], best[k - 1]);
      }
      for (int k = 0; k < peaks; ++k) {
        if (best[k].second < 0) continue;
        const int mi = best[k].second / alpha_bins, ab = best[k].second % alpha_bins;
        const float alpha = (ab + 0.5f) * 2 * kPi / alpha_bins;
        const Eigen::Matrix3f R =
            Rs.transpose() * Eigen::AngleAxisf(alpha, Vec3::UnitX()).toRotationMatrix() * m.sample_frames[mi];
        out[k].votes = best[k].first;
        out[k].camera_from_model.linear() = R;
        out[k].camera_from_model.translation() = sr - R * m.samples.points[mi];
      }
    }
  }

  return hypotheses;
}

// A group of hypotheses within cluster_distance and cluster_angle of its strongest one.
struct Cluster {
  Hypothesis best;
  Vec3 centre;
  int votes = 0;
};

// Clustering: greedy, strongest hypothesis first; the clusters_verified strongest clusters.
std::vector<Cluster> cluster(const Model& m, const HeadPoseEstimatorParams& p, std::vector<Hypothesis> hypotheses) {
  std::sort(hypotheses.begin(), hypotheses.end(),
            [](const Hypothesis& a, const Hypothesis& b) { return a.votes > b.votes; });
  std::vector<Cluster> clusters;
  const float cluster_angle = p.cluster_angle_deg * kPi / 180.0f;
  for (const Hypothesis& h : hypotheses) {
    if (h.votes == 0) break;
    const Vec3 centre = h.camera_from_model * m.centre;
    bool merged = false;
    for (Cluster& c : clusters)
      if ((c.centre - centre).norm() < p.cluster_distance &&
          rotationAngle(c.best.camera_from_model.linear(), h.camera_from_model.linear()) < cluster_angle) {
        c.votes += h.votes;
        merged = true;
        break;
      }
    if (!merged) clusters.push_back({h, centre, h.votes});
  }
  std::sort(clusters.begin(), clusters.end(), [](const Cluster& a, const Cluster& b) { return a.votes > b.votes; });
  if (int(clusters.size()) > p.clusters_verified) clusters.resize(std::size_t(p.clusters_verified));
  return clusters;
}

// Refinement and verification: every cluster coarsely on a subset of the live points, the
// winner finely on all of them; it must explain enough of the live points and be seen where the
// camera should see the model.
std::optional<HeadPoseEstimate> refineAndVerify(const Model& m, const HeadPoseEstimatorParams& p,
                                                const std::vector<Cluster>& clusters, const OrientedCloud& live,
                                                const cv::Mat& vertices) {
  const cv::Rect image(0, 0, vertices.cols, vertices.rows);
  const float cos_inlier = std::cos(p.inlier_normal_deg * kPi / 180.0f);
  const float point_gate = p.inlier_distance + p.grid_cell;
  const float end_gate = 2 * p.inlier_distance;
  const PinholeCameraf projection = fitProjection(vertices);
  const OrientedCloud coarse = evenSubset(live, p.coarse_points);
  float best_score = -1;
  Eigen::Isometry3f best_model_from_camera = Eigen::Isometry3f::Identity();
  for (const Cluster& c : clusters) {
    const Eigen::Isometry3f model_from_camera =
        refineIcp(coarse, m.dense, m.grid, c.best.camera_from_model.inverse(), p.icp_iterations, p.icp_start_distance,
                  end_gate, p.grid_cell);
    const int inliers =
        countInliers(coarse, m.dense, m.grid, model_from_camera, p.inlier_distance, point_gate, cos_inlier);
    const float support =
        modelSupport(m.samples, model_from_camera.inverse(), vertices, image, projection, p.support_tolerance);
    const float score = float(inliers) * support;
    if (score > best_score) {
      best_score = score;
      best_model_from_camera = model_from_camera;
    }
  }
  if (best_score < 0) return std::nullopt;
  best_model_from_camera =
      refineIcp(live, m.dense, m.grid, best_model_from_camera, p.fine_icp_iterations, end_gate, end_gate, p.grid_cell);
  const Eigen::Isometry3f best_pose = best_model_from_camera.inverse();
  const int best_inliers =
      countInliers(live, m.dense, m.grid, best_model_from_camera, p.inlier_distance, point_gate, cos_inlier);
  const float best_support = modelSupport(m.samples, best_pose, vertices, image, projection, p.support_tolerance);
  const float ratio = float(best_inliers) / float(live.size());
  if (best_inliers < p.min_inliers || ratio < p.min_inlier_ratio || best_support < p.min_model_support)
    return std::nullopt;
  HeadPoseEstimate e;
  e.camera_from_model = best_pose;
  e.head_centre = best_pose * m.centre;
  e.inlier_ratio = ratio;
  e.model_support = best_support;
  return e;
}

}  // namespace head_pose

std::optional<HeadPoseEstimate> HeadPoseEstimator::estimateIn(const cv::Mat& vertices, const cv::Mat& normals,
                                                              const cv::Rect& roi) const {
  // roi: the pixels whose points vote.
  const cv::Rect image(0, 0, vertices.cols, vertices.rows);
  const head_pose::Model& m = *model_;
  const HeadPoseEstimatorParams& p = params_;

  // The roi only chooses the points that vote; refinement and verification see the whole map,
  // so that a patch of smooth skin in a wrong box cannot pass for the head.
  const OrientedCloud all = voxelSample(gatherLive(vertices, normals, image), p.verify_step);
  const OrientedCloud live = evenSubset(all, p.max_live_points);
  if (int(live.size()) < p.min_inliers) return std::nullopt;
  const OrientedCloud scene = evenSubset(
      voxelSample(roi == image ? all : voxelSample(gatherLive(vertices, normals, roi), p.verify_step), p.sample_step),
      p.max_scene_samples);
  if (scene.size() < 10) return std::nullopt;
  return refineAndVerify(m, p, cluster(m, p, vote(m, p, scene)), live, vertices);
}

}  // namespace marvis_tracking

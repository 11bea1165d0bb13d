#include "marvis_tracking/icp.hpp"

#include "normal_equations.hpp"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <omp.h>

namespace marvis_tracking {
namespace {

constexpr float kLever = 0.10f;  // metres: rotations expressed as displacement at 10 cm

// The normal equations (normal_equations.hpp) with what the tracker also counts.
struct IcpEquations : NormalEquations {
  int on_model = 0;  // live points that land on the model's view
  int in_front = 0;  // ... nearer than its surface by more than the gate: occluders

  void merge(const IcpEquations& o) {
    NormalEquations::merge(o);
    on_model += o.on_model;
    in_front += o.in_front;
  }
};

// One association and linearisation pass of the live level against the reference view,
// with the live points moved by A (live camera frame -> reference camera frame).
IcpEquations accumulate(const LivePoints& live, const ModelView& ref, const PinholeCameraf& K,
                        const Eigen::Isometry3f& A, const Eigen::Vector3f& centre, const IcpParams& p) {
  const Eigen::Matrix3f R = A.linear();
  const Eigen::Vector3f t = A.translation();
  const float max_d2 = p.max_distance * p.max_distance;
  const float min_cos = std::cos(p.max_angle_deg * float(M_PI) / 180.f);
  const int rows = int(live.row_start.size()) - 1;
  IcpEquations total;
#pragma omp parallel
  {
    IcpEquations local;
    PartialSums block;
    // By rows, as over the maps: each thread sums the same points in the same order.
#pragma omp for schedule(static) nowait
    for (int v = 0; v < rows; ++v) {
      for (int k = live.row_start[std::size_t(v)]; k < live.row_start[std::size_t(v) + 1]; ++k) {
        const cv::Vec3f& vl = live.vertices[std::size_t(k)];
        const cv::Vec3f& nlv = live.normals[std::size_t(k)];
        const Eigen::Vector3f pl = R * Eigen::Vector3f(vl[0], vl[1], vl[2]) + t;
        if (pl.z() <= 0) continue;
        // The nearest pixel, rounded without libm's lround (a call per point; the range test
        // first also keeps the conversion defined).
        const float fx = K.fx * pl.x() / pl.z() + K.cx, fy = K.fy * pl.y() / pl.z() + K.cy;
        if (!(fx >= -0.5f && fy >= -0.5f && fx < ref.vertices.cols - 0.5f && fy < ref.vertices.rows - 0.5f)) continue;
        const int x = int(fx + 0.5f), y = int(fy + 0.5f);
        const cv::Vec3f& qv = ref.vertices.ptr<cv::Vec3f>(y)[x];
        const cv::Vec3f& qn = ref.normals.ptr<cv::Vec3f>(y)[x];
        if (std::isnan(qn[2])) continue;
        ++local.on_model;
        const Eigen::Vector3f q(qv[0], qv[1], qv[2]), n(qn[0], qn[1], qn[2]);
        const Eigen::Vector3f d = pl - q;
        if (d.squaredNorm() > max_d2) {
          local.in_front += pl.z() < q.z() - p.max_distance;
          continue;
        }
        const Eigen::Vector3f nl = R * Eigen::Vector3f(nlv[0], nlv[1], nlv[2]);
        if (nl.dot(n) < min_cos) continue;
        const Eigen::Vector3f lever = (pl - centre).cross(n) / kLever;
        const float J[6] = {lever.x(), lever.y(), lever.z(), n.x(), n.y(), n.z()};
        block.add(J, d.dot(n), local);
      }
    }
    block.foldInto(local);
#pragma omp critical
    total.merge(local);
  }
  return total;
}

// Rotation about `centre` (angles scaled by the lever) followed by a translation.
Eigen::Isometry3f increment(const Eigen::Matrix<double, 6, 1>& x, const Eigen::Vector3f& centre) {
  const Eigen::Vector3f w = x.head<3>().cast<float>() / kLever, t = x.tail<3>().cast<float>();
  Eigen::Matrix3f R = Eigen::Matrix3f::Identity();
  if (w.norm() > 1e-12f) R = Eigen::AngleAxisf(w.norm(), w.normalized()).toRotationMatrix();
  Eigen::Isometry3f d = Eigen::Isometry3f::Identity();
  d.linear() = R;
  d.translation() = centre - R * centre + t;
  return d;
}

// Float products of rotations drift from orthonormal by ~1e-7 per step. Isometry3f's
// inverse assumes an exact rotation, and fusion and ray casting then disagree about where
// the model is; fed back through the model, the mismatch grew threefold per frame. Each
// composed pose is projected back onto the rotations.
Eigen::Isometry3f orthonormalized(const Eigen::Isometry3f& T) {
  Eigen::Isometry3f out = T;
  out.linear() = Eigen::Quaternionf(T.linear()).normalized().toRotationMatrix();
  return out;
}

}  // namespace

cv::Mat pointToPlaneResiduals(const cv::Mat& live, const ModelView& view) {
  if (live.type() != CV_32FC3 || live.size() != view.vertices.size())
    throw std::invalid_argument("pointToPlaneResiduals: live vertices and model view differ in size or type");
  cv::Mat out(live.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  for (int v = 0; v < live.rows; ++v)
    for (int u = 0; u < live.cols; ++u) {
      const cv::Vec3f p = live.at<cv::Vec3f>(v, u), q = view.vertices.at<cv::Vec3f>(v, u),
                      n = view.normals.at<cv::Vec3f>(v, u);
      if (std::isnan(p[2]) || std::isnan(q[2]) || std::isnan(n[2])) continue;
      out.at<float>(v, u) = std::abs((p - q).dot(n));
    }
  return out;
}

void collectLivePoints(const cv::Mat& vertices, const cv::Mat& normals, const cv::Rect& area, LivePoints& out) {
  if (vertices.type() != CV_32FC3 || normals.type() != CV_32FC3 || vertices.size() != normals.size())
    throw std::invalid_argument("collectLivePoints: vertex and normal maps must be CV_32FC3 of one size");
  const cv::Rect scan = area & cv::Rect(0, 0, vertices.cols, vertices.rows);
  out.row_start.assign(std::size_t(vertices.rows) + 1, 0);
  // Counted per row in parallel, then placed per row in parallel after a prefix sum.
  auto holds = [](const cv::Vec3f& vertex, const cv::Vec3f& normal) {
    return !std::isnan(normal[2]) && !std::isnan(vertex[2]);
  };
#pragma omp parallel for schedule(static)
  for (int v = scan.y; v < scan.br().y; ++v) {
    const cv::Vec3f* vr = vertices.ptr<cv::Vec3f>(v);
    const cv::Vec3f* nr = normals.ptr<cv::Vec3f>(v);
    int n = 0;
    for (int u = scan.x; u < scan.br().x; ++u) n += holds(vr[u], nr[u]);
    out.row_start[std::size_t(v) + 1] = n;
  }
  for (int v = 0; v < vertices.rows; ++v) out.row_start[std::size_t(v) + 1] += out.row_start[std::size_t(v)];
  out.vertices.resize(std::size_t(out.row_start.back()));
  out.normals.resize(std::size_t(out.row_start.back()));
#pragma omp parallel for schedule(static)
  for (int v = scan.y; v < scan.br().y; ++v) {
    const cv::Vec3f* vr = vertices.ptr<cv::Vec3f>(v);
    const cv::Vec3f* nr = normals.ptr<cv::Vec3f>(v);
    std::size_t k = std::size_t(out.row_start[std::size_t(v)]);
    for (int u = scan.x; u < scan.br().x; ++u)
      if (holds(vr[u], nr[u])) {
        out.vertices[k] = vr[u];
        out.normals[k++] = nr[u];
      }
  }
}

int LiveFrame::validFinest() const { return points.empty() ? 0 : int(points[0].vertices.size()); }

LiveFrame makeLiveFrame(const cv::Mat& depth, const PinholeCameraf& K, int levels) {
  LiveFrame f;
  makeLiveFrame(depth, K, levels, f);
  return f;
}

void makeLiveFrame(const cv::Mat& depth, const PinholeCameraf& K, int levels, LiveFrame& f) {
  const std::vector<cv::Mat> pyramid = depthPyramid(depth, levels);
  f.vertices.resize(std::size_t(levels));
  f.normals.resize(std::size_t(levels));
  f.points.resize(std::size_t(levels));
  for (std::size_t l = 0; l < std::size_t(levels); ++l) {
    vertexMap(pyramid[l], K.level(int(l)), f.vertices[l]);
    normalMap(f.vertices[l], f.normals[l], l == 0 ? 2 : 1, 0.02f);
    // Only where the level has depth (a vertex needs it): the head's box, not the image.
    collectLivePoints(f.vertices[l], f.normals[l], depthBounds(pyramid[l]), f.points[l]);
  }
}

IcpResult alignToModel(const LiveFrame& live, const ModelView& ref, const PinholeCameraf& K,
                       const Eigen::Isometry3f& T_ref, const Eigen::Isometry3f& T_guess, const IcpParams& p) {
  IcpResult result;
  if (live.vertices.empty() || ref.vertices.empty() || ref.vertices.size() != cv::Size(K.width, K.height)) {
    result.failure = "no live frame or reference view of the intrinsics' size";
    return result;
  }
  if (live.normals.size() != live.vertices.size()) {
    result.failure = "live frame: as many normal maps as vertex maps are needed";
    return result;
  }
  // The points of each level (makeLiveFrame's, or collected here from maps made otherwise).
  std::vector<LivePoints> collected;
  if (live.points.size() != live.vertices.size()) {
    collected.resize(live.vertices.size());
    for (std::size_t l = 0; l < live.vertices.size(); ++l)
      collectLivePoints(live.vertices[l], live.normals[l], cv::Rect(0, 0, live.vertices[l].cols, live.vertices[l].rows),
                        collected[l]);
  }
  const std::vector<LivePoints>& points = collected.empty() ? live.points : collected;
  Eigen::Isometry3f A = orthonormalized(T_ref * T_guess.inverse());
  // Rotation centre: the live points' centroid in the reference frame (conditioning only).
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  const cv::Mat& v0 = live.vertices.back();
  for (int v = 0; v < v0.rows; ++v)
    for (int u = 0; u < v0.cols; ++u) {
      const cv::Vec3f& q = v0.at<cv::Vec3f>(v, u);
      if (!std::isnan(q[2])) {
        sum += Eigen::Vector3d(q[0], q[1], q[2]);
        ++n;
      }
    }
  result.live_points = int(points[0].vertices.size());
  if (n == 0 || result.live_points == 0) {
    result.failure = "no valid live depth";
    return result;
  }
  const Eigen::Vector3f centre = A * (sum / n).cast<float>();

  IcpEquations last;
  const int levels = std::min(int(live.vertices.size()), int(p.iterations.size()));
  for (int level = levels - 1; level >= 0; --level) {
    for (int it = 0; it < p.iterations[std::size_t(level)]; ++it) {
      const IcpEquations eq = accumulate(points[std::size_t(level)], ref, K, A, centre, p);
      last = eq;
      ++result.iterations;
      if (eq.count < 6) {
        result.failure = "no pairs: the live frame does not overlap the model";
        return result;
      }
      const Eigen::Matrix<double, 6, 6> H = eq.matrix();
      // A near-singular system solves to a wild update: test it before using it.
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(H / eq.count, Eigen::EigenvaluesOnly);
      result.min_eigenvalue = float(eig.eigenvalues()[0]);
      if (result.min_eigenvalue < p.min_eigenvalue) {
        result.inliers = eq.count;
        result.failure = "degenerate geometry: the motion is not determined (smallest eigenvalue " +
                         std::to_string(result.min_eigenvalue) + ")";
        return result;
      }
      const std::optional<Eigen::Matrix<double, 6, 1>> x = eq.step();
      if (!x) {
        result.failure = "normal equations not solvable (not positive definite, or an infinite step)";
        return result;
      }
      A = orthonormalized(increment(*x, centre) * A);
      if (x->norm() < p.convergence) break;
    }
  }
  result.camera_from_model = orthonormalized(A.inverse() * T_ref);
  result.inliers = last.count;
  result.model_points = last.on_model;
  result.occluding_points = last.in_front;
  result.rms = float(std::sqrt(last.sum_r2 / std::max(1, last.count)));
  // Only live points that land on the model and are not in front of it could match it: a
  // hand or an instrument before the face, or beside it, is no evidence against the pose.
  const int explainable = result.model_points - result.occluding_points;
  if (result.inliers < p.min_inliers || result.inliers < p.min_inlier_ratio * explainable)
    result.failure = "too few inliers (" + std::to_string(result.inliers) + " of " + std::to_string(explainable) +
                     " live points on the model and not in front of it)";
  else if (result.rms > p.max_rms)
    result.failure = "residual too large (" + std::to_string(result.rms * 1000) + " mm RMS)";
  result.ok = result.failure.empty();
  return result;
}

}  // namespace marvis_tracking

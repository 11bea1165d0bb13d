#include "marvis_tracking/kinfu_tracker.hpp"
#include "marvis_tracking/depth_preprocessing.hpp"
#include "marvis_tracking/model_support.hpp"
#include "marvis_tracking/surface_splatting.hpp"

#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace marvis_tracking {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// The model frame `patient_head` at the first frame: REP 103 for a body facing the camera
// upright (x anterior = towards the camera, y the patient's left = image right, z up).
Eigen::Matrix3f headFacingCamera() {
  Eigen::Matrix3f R;
  R.col(0) = Eigen::Vector3f(0, 0, -1);
  R.col(1) = Eigen::Vector3f(1, 0, 0);
  R.col(2) = Eigen::Vector3f(0, -1, 0);
  return R;
}

// Where the camera images camera-frame point p (pixels).
Eigen::Vector2f pixelOf(const PinholeCameraf& K, const Eigen::Vector3f& p) {
  return {K.fx * p.x() / p.z() + K.cx, K.fy * p.y() / p.z() + K.cy};
}

}  // namespace

const char* toString(TrackingState s) {
  switch (s) {
    case TrackingState::Reconstructing:
      return "RECONSTRUCTING";
    case TrackingState::Tracking:
      return "TRACKING";
    case TrackingState::Lost:
      return "LOST";
  }
  return "?";
}

KinfuTracker::KinfuTracker(const KinfuParams& params, const PinholeCameraf& K)
    : params_(params), K_(K), volume_(params.tsdf), head_pose_(params.head_pose) {
  if (K.width <= 0 || K.height <= 0 || !(K.fx > 0) || !(K.fy > 0))
    throw std::invalid_argument("KinfuTracker: intrinsics need a positive size and focal length");
}

void KinfuTracker::reset() {
  volume_.clear();
  head_pose_ = HeadPoseEstimator(params_.head_pose);
  state_ = TrackingState::Reconstructing;
  started_ = frozen_ = false;
  pose_ = Eigen::Isometry3f::Identity();
  view_ = ModelView{};
  live_ = LiveFrame{};
  mesh_ = TriangleMesh{};
  surface_points_.clear();
  surface_normals_.clear();
  integrated_frames_ = 0;
  recent_rms_ = 0;
  head_step_px_ = -1.f;
  yaw_min_ = 1e9f;
  yaw_max_ = -1e9f;
  fuse_min_up_m_ = -std::numeric_limits<float>::infinity();
}

namespace {
// Sliding minimum and maximum over [i - r, i + r] of n values read `stride` apart, neutral
// (+inf, 0) past the ends: van Herk / Gil-Werman, three comparisons per value whatever r.
// `g` and `h` are scratch for the prefix and suffix extremes of the blocks of 2r + 1.
void slidingMinMax(const float* lo_in, const float* hi_in, int n, int stride, int r, float* lo_out, float* hi_out,
                   std::vector<cv::Vec2f>& scratch) {
  const int k = 2 * r + 1, m = (n + 2 * r + k - 1) / k * k;  // padded length, whole blocks
  scratch.resize(std::size_t(2 * m));
  cv::Vec2f* g = scratch.data();  // (min, max) prefix
  cv::Vec2f* h = g + m;           // (min, max) suffix
  constexpr float kNone = std::numeric_limits<float>::infinity();
  auto value = [&](int j, float& lo, float& hi) {  // padded index j holds input j - r
    const int i = j - r;
    lo = i >= 0 && i < n ? lo_in[std::size_t(i) * stride] : kNone;
    hi = i >= 0 && i < n ? hi_in[std::size_t(i) * stride] : 0.f;
  };
  for (int b = 0; b < m; b += k) {
    float lo, hi;
    value(b, lo, hi);
    g[b] = cv::Vec2f(lo, hi);
    for (int j = b + 1; j < b + k; ++j) {
      value(j, lo, hi);
      g[j] = cv::Vec2f(std::min(g[j - 1][0], lo), std::max(g[j - 1][1], hi));
    }
    value(b + k - 1, lo, hi);
    h[b + k - 1] = cv::Vec2f(lo, hi);
    for (int j = b + k - 2; j >= b; --j) {
      value(j, lo, hi);
      h[j] = cv::Vec2f(std::min(h[j + 1][0], lo), std::max(h[j + 1][1], hi));
    }
  }
  for (int i = 0; i < n; ++i) {  // the window of output i is padded [i, i + 2r]
    lo_out[std::size_t(i) * stride] = std::min(h[i][0], g[i + 2 * r][0]);
    hi_out[std::size_t(i) * stride] = std::max(h[i][1], g[i + 2 * r][1]);
  }
}

}  // namespace

// Depth range per pixel (CV_32FC2) for the model's rays, cast at the pose the live frame was
// just fused at. Where the live frame has depth, the model's surface lies at it: near is that
// depth less `margin_seen`. Elsewhere near is the nearest depth that the live frame or the
// last model view shows within `reach` px (a square), less `margin`; 0 (skip) where neither
// shows anything. Far is the farthest such depth plus `margin`.
cv::Mat rayRanges(const cv::Mat& live, const cv::Mat& last_view, int reach, float margin, float margin_seen) {
  const int rows = live.rows, cols = live.cols;
  const bool have_last = !last_view.empty() && last_view.size() == live.size();
  cv::Mat lo(rows, cols, CV_32FC1), hi(rows, cols, CV_32FC1);  // what is seen; then its extremes
  for (int v = 0; v < rows; ++v) {
    const float* l = live.ptr<float>(v);
    const float* p = have_last ? last_view.ptr<float>(v) : nullptr;
    float* a = lo.ptr<float>(v);
    float* b = hi.ptr<float>(v);
    for (int u = 0; u < cols; ++u) {
      const float seen = l[u] > 0 ? l[u] : (p && p[u] > 0 ? p[u] : 0.f);
      a[u] = seen > 0 ? seen : std::numeric_limits<float>::infinity();
      b[u] = seen;
    }
  }
  cv::Mat lo_rows(rows, cols, CV_32FC1), hi_rows(rows, cols, CV_32FC1);
#pragma omp parallel
  {
    std::vector<cv::Vec2f> scratch;
#pragma omp for schedule(static)
    for (int v = 0; v < rows; ++v)
      slidingMinMax(lo.ptr<float>(v), hi.ptr<float>(v), cols, 1, reach, lo_rows.ptr<float>(v), hi_rows.ptr<float>(v),
                    scratch);
#pragma omp for schedule(static)
    for (int u = 0; u < cols; ++u)
      slidingMinMax(lo_rows.ptr<float>(0) + u, hi_rows.ptr<float>(0) + u, rows, int(lo.step1()), reach,
                    lo.ptr<float>(0) + u, hi.ptr<float>(0) + u, scratch);
  }
  cv::Mat range(rows, cols, CV_32FC2);
  for (int v = 0; v < rows; ++v) {
    const float* l = live.ptr<float>(v);
    const float* a = lo.ptr<float>(v);
    const float* b = hi.ptr<float>(v);
    cv::Vec2f* out = range.ptr<cv::Vec2f>(v);
    for (int u = 0; u < cols; ++u) {
      float near = 0.f;
      if (l[u] > 0)
        near = l[u] - margin_seen;
      else if (a[u] < std::numeric_limits<float>::infinity())
        near = a[u] - margin;
      if (b[u] > 0) near = std::max(near, 1e-3f);  // something nearby: cast, from the camera at worst
      out[u] = cv::Vec2f(near, b[u] + margin);
    }
  }
  return range;
}

bool KinfuTracker::splatsModel() const { return frozen_ && params_.splat_frozen_model && !surface_points_.empty(); }

void KinfuTracker::modelViewAt(const Eigen::Isometry3f& T, bool with_ray_ranges, ModelView& view) const {
  if (splatsModel())
    splatSurface(surface_points_, surface_normals_, K_, T, params_.z_min, params_.z_max, view_window_, view);
  else
    volume_.rayCastInto(view, K_, T, params_.z_min, params_.z_max, view_window_,
                        with_ray_ranges ? ray_range_ : cv::Mat());
}

float KinfuTracker::visibleModelShare(const Eigen::Isometry3f& T) const {
  constexpr std::size_t kStride = 8;  // a sample of the surface is enough for a share
  int facing = 0, inside = 0;
  for (std::size_t i = 0; i < surface_points_.size(); i += kStride) {
    const Eigen::Vector3f p = T * surface_points_[i];
    if (p.z() <= 0 || (T.linear() * surface_normals_[i]).dot(p) >= 0) continue;
    ++facing;
    const Eigen::Vector2f px = pixelOf(K_, p);
    inside += px.x() >= 0 && px.y() >= 0 && px.x() < float(K_.width) && px.y() < float(K_.height);
  }
  return facing ? float(inside) / float(facing) : 0.f;
}

float KinfuTracker::modelSupport(const Eigen::Isometry3f& T, const cv::Mat& depth, const cv::Mat& camera_depth,
                                 bool hidden_as_supported) const {
  ModelSupportParams params;
  params.tolerance = params_.model_support_tolerance;
  params.stride = 8;  // a sample of the surface is enough for a share
  const cv::Mat& judged = camera_depth.empty() ? depth : camera_depth;
  params.missing_violates = camera_depth.empty();
  const ModelSupport s = countModelSupport(
      surface_points_, surface_normals_, T, cv::Rect(0, 0, judged.cols, judged.rows), params,
      [&](const Eigen::Vector3f& p) {
        const Eigen::Vector2f px = pixelOf(K_, p);
        return cv::Point(int(px.x()), int(px.y()));
      },
      [&](int u, int v) { return judged.at<float>(v, u); });
  return s.ratio(hidden_as_supported);
}

cv::Rect KinfuTracker::trackedHeadRoi() const {
  const int margin = head_step_px_ < 0 ? 40 : std::min(60, 12 + int(std::ceil(2.f * head_step_px_)));
  return trackedHeadRoi(margin);
}

cv::Rect KinfuTracker::trackedHeadRoi(int margin) const {
  if (!frozen_ || state_ != TrackingState::Tracking || view_.depth.empty()) return {};
  const cv::Rect seen = depthBounds(view_.depth);
  if (seen.empty()) return {};
  return cv::Rect(seen.x - margin, seen.y - margin, seen.width + 2 * margin, seen.height + 2 * margin) &
         cv::Rect(0, 0, view_.depth.cols, view_.depth.rows);
}

void KinfuTracker::updateView(FrameReport& report) {
  const auto t0 = Clock::now();
  modelViewAt(pose_, true, view_);  // the last view is spent (its depth made the ray ranges)
  report.times.raycast_ms += msSince(t0);
}

namespace {

// Height in the model frame (its z, up) of a point in the camera frame of camera_from_model:
// row 2 of model_from_camera, (R^T p - R^T t).z = up . p + offset.
struct ModelHeight {
  Eigen::Vector3f up;
  float offset;
  float of(const Eigen::Vector3f& p) const { return up.dot(p) + offset; }
};

ModelHeight modelHeight(const Eigen::Isometry3f& camera_from_model) {
  const Eigen::Vector3f up = camera_from_model.linear().transpose().row(2).transpose();
  return {up, -up.dot(camera_from_model.translation())};
}

}  // namespace

// What is fused of a frame's depth: all of it but the pixels at its edges and what lies below
// the neck cut (model z < fuse_min_up_m_); in fused_ when anything is taken off.
const cv::Mat& KinfuTracker::fusedDepth(const cv::Mat& depth) {
  const bool at_edges = params_.fuse_edge_margin_px > 0, below_cut = std::isfinite(fuse_min_up_m_);
  if (!at_edges && !below_cut) return depth;
  if (at_edges)
    eraseAtEdges(depth, params_.fuse_edge_margin_px, params_.fuse_edge_jump_m, fused_);
  else
    depth.copyTo(fused_);
  if (!below_cut) return fused_;
  const ModelHeight height = modelHeight(pose_);
  const cv::Rect box = depthBounds(fused_);
  for (int v = box.y; v < box.y + box.height; ++v) {
    float* row = fused_.ptr<float>(v);
    const float yr = (float(v) - K_.cy) / K_.fy;
    for (int u = box.x; u < box.x + box.width; ++u) {
      const float z = row[u];
      if (!(z > 0)) continue;
      const Eigen::Vector3f p(((float(u) - K_.cx) / K_.fx) * z, yr * z, z);
      if (height.of(p) < fuse_min_up_m_) row[u] = 0.f;
    }
  }
  return fused_;
}

void KinfuTracker::integrateAndView(const cv::Mat& depth_in, FrameReport& report) {
  const auto t0 = Clock::now();
  const cv::Mat& depth = fusedDepth(depth_in);
  volume_.integrate(depth, K_, pose_);
  report.times.integrate_ms += msSince(t0);
  report.integrated = true;
  ++integrated_frames_;
  // Yaw of the camera about the head's vertical axis, for the automatic finish.
  const Eigen::Vector3f cam_in_model = pose_.inverse().translation();
  const float yaw = std::atan2(cam_in_model.y(), cam_in_model.x()) * 180.f / float(M_PI);
  yaw_min_ = std::min(yaw_min_, yaw);
  yaw_max_ = std::max(yaw_max_, yaw);
  updateView(report);
}

void KinfuTracker::start(const cv::Mat& depth, FrameReport& report) {
  // One pass: the points' mean places the model; their heights along its up axis (the
  // rotation is fixed before the centre is known) find the head's lowest points.
  const Eigen::Matrix3f facing = headFacingCamera();
  const Eigen::Vector3f up = facing.transpose().row(2).transpose();
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  std::vector<float> heights;  // up . p; the model's offset, known with the centre, added after
  if (params_.neck_cut_m >= 0) heights.reserve(depth.total());
  int n = 0;
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u)
      if (const float z = depth.at<float>(v, u); z > 0) {
        const Eigen::Vector3f p((u - K_.cx) * z / K_.fx, (v - K_.cy) * z / K_.fy, z);
        sum += p.cast<double>();
        if (params_.neck_cut_m >= 0) heights.push_back(up.dot(p));
        ++n;
      }
  if (n < params_.min_start_points) {
    report.message = "waiting for the head: " + std::to_string(n) + " valid depth pixels";
    return;
  }
  pose_.linear() = facing;
  pose_.translation() = (sum / n).cast<float>() + Eigen::Vector3f(0, 0, params_.head_centre_depth);
  if (params_.neck_cut_m >= 0) {
    // The head's lowest points in this first view, in the model frame (z up).
    // Adding the offset keeps the order, so it goes onto the chosen height alone.
    std::nth_element(heights.begin(), heights.begin() + heights.size() / 50, heights.end());
    fuse_min_up_m_ = (heights[heights.size() / 50] + modelHeight(pose_).offset) - params_.neck_cut_m;
  }
  started_ = true;
  report.tracked = true;
  report.message = "model started";
  integrateAndView(depth, report);
}

bool KinfuTracker::trackIcp(const LiveFrame& live, const ModelView& ref, const Eigen::Isometry3f& ref_pose,
                            const Eigen::Isometry3f& guess, FrameReport& report) {
  const auto t0 = Clock::now();
  report.icp = alignToModel(live, ref, K_, ref_pose, guess, params_.icp);
  report.times.icp_ms += msSince(t0);
  if (report.icp.ok && recent_rms_ > 0 && report.icp.rms > params_.rms_jump_floor &&
      report.icp.rms > params_.rms_jump_factor * recent_rms_) {
    report.icp.ok = false;
    report.icp.failure = "residual jump (" + std::to_string(report.icp.rms * 1000) + " mm RMS against " +
                         std::to_string(recent_rms_ * 1000) + " mm)";
  }
  if (report.icp.ok) {
    // The model's origin is the head's centre: its move is the head's, without the lever of a turn.
    const Eigen::Isometry3f& fit = report.icp.camera_from_model;
    const float step_deg = Eigen::AngleAxisf(fit.linear() * guess.linear().transpose()).angle() * 180.f / float(M_PI);
    const float step_m = (fit.translation() - guess.translation()).norm();
    if ((params_.max_icp_step_deg > 0 && step_deg > params_.max_icp_step_deg) ||
        (params_.max_icp_step_m > 0 && step_m > params_.max_icp_step_m)) {
      report.icp.ok = false;
      report.icp.failure = "implausible step (" + std::to_string(step_deg) + " deg, " + std::to_string(step_m * 1000) +
                           " mm in one frame)";
    }
  }
  if (!report.icp.ok) return false;
  recent_rms_ = recent_rms_ > 0 ? 0.9f * recent_rms_ + 0.1f * report.icp.rms : report.icp.rms;
  pose_ = report.icp.camera_from_model;
  return true;
}

// Global registration to the model, then ICP against the model seen at that pose.
bool KinfuTracker::recoverWithHeadPose(const LiveFrame& live, FrameReport& report) {
  if (!params_.recovery || !head_pose_.trained()) return false;
  const auto t0 = Clock::now();
  const auto estimate = head_pose_.estimate(live.vertices[0], live.normals[0]);
  if (!estimate) {
    report.times.recovery_ms += msSince(t0);
    return false;
  }
  // A new pose: the last view says nothing about where this one's rays hit, so no ray ranges.
  ModelView guess_view;
  modelViewAt(estimate->camera_from_model, false, guess_view);
  const float saved_rms = recent_rms_;
  recent_rms_ = 0;  // the jump test compares against tracking before the failure: not here
  IcpResult before = report.icp;
  const bool ok = trackIcp(live, guess_view, estimate->camera_from_model, estimate->camera_from_model, report);
  report.times.recovery_ms += msSince(t0);
  if (!ok) {
    recent_rms_ = saved_rms;
    report.icp = before;
  }
  return ok;
}

// A fit of the frozen model after a loss is taken only when it is well determined; otherwise
// the pose goes back to where it was lost (min_reacquire_eigenvalue).
bool KinfuTracker::reacquires(bool was_lost, const Eigen::Isometry3f& last_pose, float last_rms, FrameReport& report) {
  if (!was_lost || !frozen_ || !(params_.min_reacquire_eigenvalue > 0) ||
      report.icp.min_eigenvalue >= params_.min_reacquire_eigenvalue)
    return true;
  pose_ = last_pose;
  recent_rms_ = last_rms;  // a refused fit is no reference for the residual jump test
  report.icp.ok = false;
  report.icp.failure = "not tracked again yet: the fit is not well determined (smallest eigenvalue " +
                       std::to_string(report.icp.min_eigenvalue) + ", at least " +
                       std::to_string(params_.min_reacquire_eigenvalue) +
                       " wanted; a shoulder or the chair fits as well as the head)";
  return false;
}

FrameReport KinfuTracker::process(const cv::Mat& depth, const cv::Mat& raw, const cv::Mat& camera_depth) {
  if (depth.type() != CV_32FC1) throw std::invalid_argument("KinfuTracker: expected CV_32FC1 depth in metres");
  if (!raw.empty() && (raw.type() != CV_32FC1 || raw.size() != depth.size()))
    throw std::invalid_argument("KinfuTracker: unfiltered depth differs from the filtered depth in size or type");
  if (!camera_depth.empty() && (camera_depth.type() != CV_32FC1 || camera_depth.size() != depth.size()))
    throw std::invalid_argument("KinfuTracker: the camera's depth differs from the segmented depth in size or type");
  const cv::Mat& fused = raw.empty() ? depth : raw;
  // Where the model view is needed (part of its time): rays are marched near what the live frame or
  // the last view saw (ray casting only), within the live head's rectangle.
  const auto t_view = Clock::now();
  view_window_ = cv::Rect();
  if (params_.view_margin_px >= 0) {
    const cv::Rect live = depthBounds(depth);
    const int m = params_.view_margin_px;
    if (!live.empty())
      view_window_ = cv::Rect(live.x - m, live.y - m, live.width + 2 * m, live.height + 2 * m) &
                     cv::Rect(0, 0, depth.cols, depth.rows);
  }
  ray_range_ = cv::Mat();
  if (params_.ray_reach_px >= 0 && !splatsModel()) {
    // Only the window is cast: the ranges are needed there only.
    const cv::Rect area = view_window_.empty() ? cv::Rect(0, 0, depth.cols, depth.rows) : view_window_;
    const bool have_view = view_.depth.size() == depth.size();
    ray_range_ = rayRanges(depth(area), have_view ? view_.depth(area) : cv::Mat(), params_.ray_reach_px,
                           params_.ray_margin, params_.ray_margin_seen);
  }
  if (depth.cols != K_.width || depth.rows != K_.height)
    throw std::invalid_argument("KinfuTracker: depth is " + std::to_string(depth.cols) + "x" +
                                std::to_string(depth.rows) + " but the intrinsics are " + std::to_string(K_.width) +
                                "x" + std::to_string(K_.height));
  FrameReport report;
  report.times.raycast_ms = msSince(t_view);
  if (!started_) {
    start(fused, report);
    report.state = state_;
    return report;
  }
  const auto t0 = Clock::now();
  makeLiveFrame(depth, K_, params_.pyramid_levels, live_);
  const LiveFrame& live = live_;
  report.times.maps_ms = msSince(t0);

  const bool was_lost = state_ == TrackingState::Lost;
  const Eigen::Isometry3f last_pose = pose_;
  const float last_rms = recent_rms_;
  bool ok = trackIcp(live, view_, pose_, pose_, report) && reacquires(was_lost, last_pose, last_rms, report);
  if (!ok && recoverWithHeadPose(live, report) && reacquires(was_lost, last_pose, last_rms, report)) {
    ok = true;
    (was_lost ? report.relocalized : report.recovered) = true;
  }
  if (ok && frozen_ && params_.min_model_support > 0 && !surface_points_.empty()) {
    report.model_support = modelSupport(pose_, depth, camera_depth, was_lost);
    if (report.model_support < params_.min_model_support) {
      pose_ = last_pose;  // a wrong fit: the view stays at the last good pose
      recent_rms_ = last_rms;
      state_ = TrackingState::Lost;
      report.tracked = report.recovered = report.relocalized = false;
      report.message = "the model is not where the depth is: " + std::to_string(int(report.model_support * 100)) +
                       " % of its visible surface has depth at it";
      report.state = state_;
      return report;
    }
  }
  if (ok && frozen_ && params_.min_visible_model_share > 0 && !surface_points_.empty()) {
    report.visible_model_share = visibleModelShare(pose_);
    if (report.visible_model_share < params_.min_visible_model_share) {
      state_ = TrackingState::Lost;
      updateView(report);  // ICP follows the head from here
      report.message = "head partly out of view: " + std::to_string(int(report.visible_model_share * 100)) +
                       " % of the model in the image";
      report.state = state_;
      return report;
    }
  }
  if (ok) {
    report.tracked = true;
    if (!frozen_) {
      state_ = TrackingState::Reconstructing;
      integrateAndView(fused, report);
      if (params_.auto_finish_yaw_span_deg > 0 && integrated_frames_ >= params_.auto_finish_min_frames &&
          coversEnoughViews() && finishReconstruction())
        report.message = "reconstruction finished: the views span enough yaw";
      else if (params_.auto_finish_after_frames > 0 && integrated_frames_ >= params_.auto_finish_after_frames &&
               finishReconstruction())
        report.message = "reconstruction finished after " + std::to_string(integrated_frames_) + " frames";
    } else {
      const bool followed = state_ == TrackingState::Tracking && !was_lost;
      state_ = TrackingState::Tracking;
      head_step_px_ =
          followed ? (pixelOf(K_, pose_.translation()) - pixelOf(K_, last_pose.translation())).norm() : -1.f;
      updateView(report);
    }
  } else {
    report.message = report.icp.failure;
    state_ = TrackingState::Lost;  // the model view stays at the last good pose
    head_step_px_ = -1.f;
  }
  report.state = state_;
  return report;
}

void KinfuTracker::checkRuntimeParams(const KinfuParams& p) {
  if (!(p.icp.max_distance > 0) || !(p.icp.max_angle_deg > 0) || p.icp.max_angle_deg > 90)
    throw std::invalid_argument("kinfu: ICP gates must be a positive distance and an angle in (0, 90] deg");
  if (!(p.z_max > p.z_min)) throw std::invalid_argument("kinfu: z_max must lie beyond z_min");
  if (p.auto_finish_min_frames < 1 || p.auto_finish_after_frames < 0 || p.auto_finish_yaw_span_deg < 0)
    throw std::invalid_argument("kinfu: the automatic end needs min_frames >= 1, after_frames >= 0, yaw >= 0");
}

void KinfuTracker::setRuntimeParams(const KinfuParams& p) {
  checkRuntimeParams(p);
  params_.icp.max_distance = p.icp.max_distance;
  params_.icp.max_angle_deg = p.icp.max_angle_deg;
  params_.z_max = p.z_max;
  params_.auto_finish_yaw_span_deg = p.auto_finish_yaw_span_deg;
  params_.auto_finish_min_frames = p.auto_finish_min_frames;
  params_.auto_finish_after_frames = p.auto_finish_after_frames;
  params_.recovery = p.recovery;
}

bool KinfuTracker::coversEnoughViews() const { return yaw_max_ - yaw_min_ >= params_.auto_finish_yaw_span_deg; }

void KinfuTracker::freeze() {
  frozen_ = true;
  if (state_ == TrackingState::Reconstructing) state_ = TrackingState::Tracking;
  surface_points_.clear();
  surface_normals_.clear();
  if (mesh_.vertices.size() >= 100) {
    surface_points_.reserve(mesh_.vertices.size());
    surface_normals_.reserve(mesh_.vertices.size());
    for (std::size_t i = 0; i < mesh_.vertices.size(); ++i)
      if (mesh_.normals[i].squaredNorm() > 0.5f) {
        surface_points_.push_back(mesh_.vertices[i]);
        surface_normals_.push_back(mesh_.normals[i].normalized());
      }
    head_pose_.train(surface_points_, surface_normals_);
  }
}

bool KinfuTracker::finishReconstruction(std::string* why) {
  if (!started_) {
    if (why) *why = "no model yet: no head has been seen";
    return false;
  }
  if (frozen_) {
    if (why) *why = "reconstruction already finished";
    return false;
  }
  mesh_ = extractMesh(volume_);
  freeze();
  return true;
}

void KinfuTracker::saveModel(const std::string& prefix) const {
  if (!started_) throw std::runtime_error("no model to save: reconstruction has not started");
  volume_.save(prefix + ".tsdf");
  writePly(frozen_ ? mesh_ : extractMesh(volume_), prefix + ".ply");
}

void KinfuTracker::setPoseGuess(const Eigen::Isometry3f& T) {
  pose_ = T;
  // The last frame's window and ray ranges say where the head was, not where the guess puts it.
  view_window_ = cv::Rect();
  ray_range_ = cv::Mat();
  FrameReport unused;
  if (started_) updateView(unused);
}

KinfuTracker::SavedModel KinfuTracker::readModel(const std::string& prefix) {
  TsdfVolume volume = TsdfVolume::load(prefix + ".tsdf");
  TriangleMesh mesh = extractMesh(volume);
  return SavedModel{std::move(volume), std::move(mesh)};
}

void KinfuTracker::adoptModel(SavedModel model) {
  reset();
  volume_ = std::move(model.volume);
  mesh_ = std::move(model.mesh);
  started_ = true;
  freeze();
  state_ = TrackingState::Lost;  // the head's pose is unknown until relocalized
}

}  // namespace marvis_tracking

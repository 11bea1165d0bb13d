#include "marvis_tracking/face_segmentation.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace marvis_tracking {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

cv::Rect scaleRect(const cv::Rect& r, double sx, double sy) {
  return cv::Rect(int(std::lround(r.x * sx)), int(std::lround(r.y * sy)), int(std::lround(r.width * sx)),
                  int(std::lround(r.height * sy)));
}

}  // namespace

float medianDepth(const cv::Mat& depth, const cv::Rect& rect) {
  const cv::Rect mid = cv::Rect(rect.x + rect.width / 4, rect.y + rect.height / 4, rect.width / 2, rect.height / 2) &
                       cv::Rect(0, 0, depth.cols, depth.rows);
  std::vector<float> d;
  for (int v = mid.y; v < mid.br().y; ++v)
    for (int u = mid.x; u < mid.br().x; ++u)
      if (const float z = depth.at<float>(v, u); z > 0) d.push_back(z);
  if (d.empty()) return 0;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

FaceSegmenter::FaceSegmenter(const FaceSegmentationParams& params) : params_(params), detector_(params.detector) {
  if (!(params.z_max > 0) || params.head_width <= 0 || params.depth_behind <= 0 || params.depth_in_front <= 0)
    throw std::invalid_argument("face segmentation: z_max, head_width and the depth band must be positive");
}

void FaceSegmenter::reset() {
  detector_.reset();
  last_face_.reset();
  frames_without_face_ = 0;
}

SegmentedDepth FaceSegmenter::process(const cv::Mat& colour, const cv::Mat& depth, bool restrict_to_head, bool is_bgr,
                                      bool detect_face) {
  if (colour.empty() || depth.empty()) throw std::invalid_argument("face segmentation: empty image");
  if (depth.type() != CV_16UC1 && depth.type() != CV_32FC1)
    throw std::invalid_argument("face segmentation: depth must be 16UC1 (mm) or 32FC1 (m)");
  const double sx = double(depth.cols) / colour.cols, sy = double(depth.rows) / colour.rows;
  if (std::abs(sx - sy) > 1e-6) throw std::invalid_argument("face segmentation: colour and depth aspect ratios differ");
  SegmentedDepth out;

  auto t0 = Clock::now();
  cv::Mat metres = depth.type() == CV_16UC1 ? depthToMetres(depth) : depth.clone();
  cutBeyond(metres, params_.z_max);
  const double cut_ms = msSince(t0);

  t0 = Clock::now();
  std::optional<cv::Rect> face = detect_face ? detector_.detect(colour, is_bgr) : std::nullopt;
  // A "face" without depth in front of the cut is a picture on the wall behind the patient:
  // drop it, and search the whole image next time instead of near it.
  if (face && medianDepth(metres, scaleRect(*face, sx, sy) & cv::Rect(0, 0, depth.cols, depth.rows)) <= 0) {
    face.reset();
    detector_.reset();
  }
  out.detect_ms = msSince(t0);
  out.face_detected = face.has_value();
  if (face) {
    last_face_ = face;
    frames_without_face_ = 0;
  } else if (detect_face && last_face_ && ++frames_without_face_ > params_.keep_face_frames) {
    last_face_.reset();
  }
  if (last_face_) out.face = scaleRect(*last_face_, sx, sy) & cv::Rect(0, 0, depth.cols, depth.rows);

  t0 = Clock::now();
  if (restrict_to_head) {
    cv::Mat kept(metres.size(), CV_32FC1, cv::Scalar(0));
    const float z_face = out.face ? medianDepth(metres, *out.face) : 0.f;
    if (z_face > 0) {
      const cv::Rect& f = *out.face;
      const int w = int(f.width * params_.head_width);
      const cv::Rect head(f.x + f.width / 2 - w / 2, int(f.y - params_.head_above * f.height), w,
                          int(f.height * (1 + params_.head_above + params_.head_below)));
      out.head_roi = head & cv::Rect(0, 0, metres.cols, metres.rows);
      const float lo = z_face - params_.depth_in_front, hi = z_face + params_.depth_behind;
      for (int v = out.head_roi.y; v < out.head_roi.br().y; ++v) {
        const float* src = metres.ptr<float>(v);
        float* dst = kept.ptr<float>(v);
        for (int u = out.head_roi.x; u < out.head_roi.br().x; ++u)
          if (src[u] >= lo && src[u] <= hi) dst[u] = src[u];
      }
    }
    metres = kept;
  }
  const cv::Rect bounds = cv::boundingRect(metres > 0);  // the pixels that hold depth
  if (!restrict_to_head) out.head_roi = bounds;
  out.raw_m = metres;
  out.depth_m = cv::Mat(metres.size(), CV_32FC1, cv::Scalar(0));
  if (!bounds.empty()) {
    // Filtering the bounds (plus the window's reach) is the same as filtering everything:
    // no pixel outside holds depth.
    const int r = params_.bilateral.radius;
    const cv::Rect grown = cv::Rect(bounds.x - r, bounds.y - r, bounds.width + 2 * r, bounds.height + 2 * r) &
                           cv::Rect(0, 0, metres.cols, metres.rows);
    bilateralFilterDepth(metres(grown), params_.bilateral).copyTo(out.depth_m(grown));
  }
  out.filter_ms = cut_ms + msSince(t0);
  return out;
}

}  // namespace marvis_tracking

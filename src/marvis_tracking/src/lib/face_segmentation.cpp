#include "marvis_tracking/face_segmentation.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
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

float medianOf(std::vector<float>& v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The depth at every step-th pixel: the blob search needs outlines, not detail.
cv::Mat subsampled(const cv::Mat& depth_m, int step) {
  cv::Mat z((depth_m.rows + step - 1) / step, (depth_m.cols + step - 1) / step, CV_32FC1);
  for (int v = 0; v < z.rows; ++v)
    for (int u = 0; u < z.cols; ++u) z.at<float>(v, u) = depth_m.at<float>(v * step, u * step);
  return z;
}

// One connected depth region of the grid: 4-neighbours with depth within `jump` of each
// other, flood-filled from `start` and, when `window` is not empty, kept inside it.
// Marks its cells in `label` with `id`; returns its cells.
std::vector<cv::Point> floodRegion(const cv::Mat& z, cv::Mat& label, cv::Point start, int id, float jump,
                                   const cv::Rect& window = cv::Rect()) {
  const cv::Rect grid = window.empty() ? cv::Rect(0, 0, z.cols, z.rows) : window & cv::Rect(0, 0, z.cols, z.rows);
  std::vector<cv::Point> cells;
  std::deque<cv::Point> open{start};
  label.at<int>(start) = id;
  while (!open.empty()) {
    const cv::Point p = open.front();
    open.pop_front();
    cells.push_back(p);
    const float zp = z.at<float>(p);
    for (const cv::Point d : {cv::Point(1, 0), cv::Point(-1, 0), cv::Point(0, 1), cv::Point(0, -1)}) {
      const cv::Point q = p + d;
      if (!grid.contains(q) || label.at<int>(q) != 0) continue;
      const float zq = z.at<float>(q);
      if (zq <= 0 || std::abs(zq - zp) > jump) continue;
      label.at<int>(q) = id;
      open.push_back(q);
    }
  }
  return cells;
}

// The grid cells' box in depth pixels, grown by `margin` per side, and their median depth.
HeadRegion regionOf(const std::vector<cv::Point>& cells, const cv::Mat& z, int step, float margin,
                    const cv::Size& image) {
  int u0 = INT32_MAX, v0 = INT32_MAX, u1 = -1, v1 = -1;
  std::vector<float> depths;
  depths.reserve(cells.size());
  for (const cv::Point& c : cells) {
    u0 = std::min(u0, c.x), u1 = std::max(u1, c.x), v0 = std::min(v0, c.y), v1 = std::max(v1, c.y);
    depths.push_back(z.at<float>(c));
  }
  const int w = (u1 - u0 + 1) * step, h = (v1 - v0 + 1) * step;
  const int mx = int(w * margin), my = int(h * margin);
  HeadRegion r;
  r.roi = cv::Rect(u0 * step - mx, v0 * step - my, w + 2 * mx, h + 2 * my) & cv::Rect(cv::Point(0, 0), image);
  r.z = medianOf(depths);
  return r;
}

// The head part of a region: its rows from the top down to where it widens beyond a head
// (the shoulders) or is a head tall. Empty when that part is not head-sized.
std::vector<cv::Point> headPart(std::vector<cv::Point> cells, const cv::Mat& z, int step, float fx,
                                const HeadBlobParams& p) {
  std::sort(cells.begin(), cells.end(), [](const cv::Point& a, const cv::Point& b) { return a.y < b.y; });
  std::vector<float> depths;
  for (const cv::Point& c : cells) depths.push_back(z.at<float>(c));
  const float z_region = medianOf(depths);  // the scale of the whole region, for its rows' widths
  const float metres_per_cell = step * z_region / fx;
  std::vector<cv::Point> head;
  float widest = 0;
  const int top = cells.front().y;
  for (std::size_t i = 0; i < cells.size();) {
    const int row = cells[i].y;
    if ((row - top + 1) * metres_per_cell > p.max_height) break;
    int lo = INT32_MAX, hi = -1;
    std::size_t j = i;
    for (; j < cells.size() && cells[j].y == row; ++j) lo = std::min(lo, cells[j].x), hi = std::max(hi, cells[j].x);
    const float width = (hi - lo + 1) * metres_per_cell;
    if (width > p.max_width) break;  // shoulders, a body or a wall
    widest = std::max(widest, width);
    head.insert(head.end(), cells.begin() + i, cells.begin() + j);
    i = j;
  }
  if (head.empty()) return head;
  const float height = (head.back().y - top + 1) * metres_per_cell;
  if (widest < p.min_width || height < p.min_height) head.clear();
  return head;
}

void checkBlobInput(const cv::Mat& depth_m, float fx, const HeadBlobParams& p) {
  if (depth_m.type() != CV_32FC1) throw std::invalid_argument("head blob: depth must be CV_32FC1 metres");
  if (!(fx > 0) || p.step < 1 || !(p.min_width > 0) || p.max_width < p.min_width || p.max_height < p.min_height)
    throw std::invalid_argument("head blob: focal length, step and head sizes must be positive and ordered");
}

}  // namespace

const char* toString(HeadSource source) {
  switch (source) {
    case HeadSource::FaceDetector:
      return "face detector";
    case HeadSource::DepthBlob:
      return "depth blob";
    case HeadSource::UserPoint:
      return "user point";
    default:
      return "none";
  }
}

std::optional<HeadRegion> findHeadBlob(const cv::Mat& depth_m, float fx, const HeadBlobParams& p) {
  checkBlobInput(depth_m, fx, p);
  const cv::Mat z = subsampled(depth_m, p.step);
  cv::Mat label(z.size(), CV_32SC1, cv::Scalar(0));
  std::optional<HeadRegion> nearest;
  int id = 0;
  for (int v = 0; v < z.rows; ++v)
    for (int u = 0; u < z.cols; ++u) {
      if (z.at<float>(v, u) <= 0 || label.at<int>(v, u) != 0) continue;
      const std::vector<cv::Point> region = floodRegion(z, label, cv::Point(u, v), ++id, p.depth_jump);
      // Specks of a few cells cannot be a head: skip them before sorting their rows.
      const float cell = p.step * z.at<float>(v, u) / fx;
      if (region.size() * cell * cell < 0.5f * p.min_width * p.min_height) continue;
      const std::vector<cv::Point> head = headPart(region, z, p.step, fx, p);
      if (head.empty()) continue;
      const HeadRegion r = regionOf(head, z, p.step, p.margin, depth_m.size());
      if (!nearest || r.z < nearest->z) nearest = r;
    }
  return nearest;
}

std::optional<HeadRegion> headRegionAt(const cv::Mat& depth_m, cv::Point seed, float fx, const HeadBlobParams& p) {
  checkBlobInput(depth_m, fx, p);
  const cv::Mat z = subsampled(depth_m, p.step);
  const cv::Point centre(seed.x / p.step, seed.y / p.step);
  // The valid cell nearest to the seed, within a few cells (a click lands on a hole, an edge).
  constexpr int kReach = 3;
  std::optional<cv::Point> start;
  int best = INT32_MAX;
  for (int dv = -kReach; dv <= kReach; ++dv)
    for (int du = -kReach; du <= kReach; ++du) {
      const cv::Point q = centre + cv::Point(du, dv);
      if (!cv::Rect(0, 0, z.cols, z.rows).contains(q) || z.at<float>(q) <= 0) continue;
      if (du * du + dv * dv < best) best = du * du + dv * dv, start = q;
    }
  if (!start) return std::nullopt;
  const int half = int(std::ceil(0.5f * p.max_height * fx / (z.at<float>(*start) * p.step)));
  const cv::Rect square(centre.x - half, centre.y - half, 2 * half + 1, 2 * half + 1);
  cv::Mat label(z.size(), CV_32SC1, cv::Scalar(0));
  return regionOf(floodRegion(z, label, *start, 1, p.depth_jump, square), z, p.step, p.margin, depth_m.size());
}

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

namespace {
void validate(const FaceSegmentationParams& params) {
  if (!(params.z_max > 0) || !(params.head_width > 0) || !(params.depth_behind > 0) || !(params.depth_in_front > 0))
    throw std::invalid_argument("face segmentation: z_max, head_width and the depth band must be positive");
  if (!(params.focal_px > 0)) throw std::invalid_argument("face segmentation: focal_px must be positive");
  if (params.bilateral.radius < 0 || !(params.bilateral.sigma_d > 0) || !(params.bilateral.sigma_c > 0))
    throw std::invalid_argument("face segmentation: the bilateral filter needs radius >= 0 and positive sigmas");
}
}  // namespace

FaceSegmenter::FaceSegmenter(const FaceSegmentationParams& params) : params_(params), detector_(params.detector) {
  validate(params);
}

void FaceSegmenter::setParams(const FaceSegmentationParams& params) {
  FaceSegmentationParams next = params;
  next.detector = params_.detector;
  next.focal_px = params_.focal_px;
  validate(next);
  params_ = next;
}

void FaceSegmenter::reset() {
  detector_.reset();
  last_face_.reset();
  frames_without_face_ = 0;
  frames_since_detection_ = 0;
  user_point_.reset();
}

void FaceSegmenter::setUserPoint(cv::Point2f depth_px) {
  if (!std::isfinite(depth_px.x) || !std::isfinite(depth_px.y))
    throw std::invalid_argument("face segmentation: the user point must be finite");
  user_point_ = depth_px;
}

void FaceSegmenter::setFocalLength(float fx_depth_px) {
  if (!(fx_depth_px > 0)) throw std::invalid_argument("face segmentation: the focal length must be positive");
  params_.focal_px = fx_depth_px;
}

std::optional<HeadRegion> FaceSegmenter::headFromFace(const cv::Mat& metres, const cv::Rect& f) const {
  const float z_face = medianDepth(metres, f);
  if (z_face <= 0) return std::nullopt;
  return HeadRegion{headBoxOfFace(f, params_, metres.size()), z_face};
}

cv::Rect headBoxOfFace(const cv::Rect& f, const FaceSegmentationParams& p, cv::Size image) {
  const int w = int(f.width * p.head_width);
  const cv::Rect head(f.x + f.width / 2 - w / 2, int(f.y - p.head_above * f.height), w,
                      int(f.height * (1 + p.head_above + p.head_below)));
  return head & cv::Rect(0, 0, image.width, image.height);
}

std::optional<HeadRegion> FaceSegmenter::headRegion(const cv::Mat& metres, const std::optional<cv::Rect>& face,
                                                    HeadSource& source) {
  // The user's point first: it is what the user asked for. It stays where it was put.
  if (user_point_) {
    const cv::Point seed(int(std::lround(user_point_->x)), int(std::lround(user_point_->y)));
    if (auto r = headRegionAt(metres, seed, params_.focal_px, params_.blob)) {
      source = HeadSource::UserPoint;
      return r;
    }
    user_point_.reset();  // no depth near it any more: the head has gone
  }
  if (face)
    if (auto r = headFromFace(metres, *face)) {
      source = HeadSource::FaceDetector;
      return r;
    }
  if (params_.blob_after_frames >= 0 && frames_since_detection_ >= params_.blob_after_frames)
    if (auto r = findHeadBlob(metres, params_.focal_px, params_.blob)) {
      source = HeadSource::DepthBlob;
      return r;
    }
  return std::nullopt;
}

SegmentedDepth FaceSegmenter::process(const cv::Mat& colour, const cv::Mat& depth, bool restrict_to_head, bool is_bgr,
                                      bool detect_face, const cv::Rect& keep_only) {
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
  // A face counts only where depth lies in front of the cut (below), so the whole-image
  // searches need cover only that: a fraction of the image, and the fallback stages' cost.
  const cv::Rect in_front = depthBounds(metres);
  std::optional<cv::Rect> face;
  if (detect_face && !in_front.empty()) {
    const int margin = int(std::ceil(0.1 * colour.cols));  // registration and the head's motion
    const cv::Rect r = scaleRect(in_front, 1 / sx, 1 / sy);
    // keep_only: the tracker holds the head, so the face keeps its size between frames.
    face = detector_.detect(colour, is_bgr,
                            cv::Rect(r.x - margin, r.y - margin, r.width + 2 * margin, r.height + 2 * margin),
                            !restrict_to_head && !keep_only.empty());
  }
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
    frames_since_detection_ = 0;
  } else {
    ++frames_since_detection_;  // frames not searched count too: no face came from them either
    if (detect_face && last_face_ && ++frames_without_face_ > params_.keep_face_frames) last_face_.reset();
  }
  if (last_face_) out.face = scaleRect(*last_face_, sx, sy) & cv::Rect(0, 0, depth.cols, depth.rows);

  t0 = Clock::now();
  if (restrict_to_head) {
    cv::Mat kept(metres.size(), CV_32FC1, cv::Scalar(0));
    if (const auto head = headRegion(metres, out.face, out.head_source)) {
      out.head_roi = head->roi;
      const float lo = head->z - params_.depth_in_front, hi = head->z + params_.depth_behind;
      for (int v = out.head_roi.y; v < out.head_roi.br().y; ++v) {
        const float* src = metres.ptr<float>(v);
        float* dst = kept.ptr<float>(v);
        for (int u = out.head_roi.x; u < out.head_roi.br().x; ++u)
          if (src[u] >= lo && src[u] <= hi) dst[u] = src[u];
      }
    }
    metres = kept;
  } else if (!keep_only.empty()) {
    cv::Mat kept(metres.size(), CV_32FC1, cv::Scalar(0));
    const cv::Rect area = keep_only & cv::Rect(0, 0, metres.cols, metres.rows);
    metres(area).copyTo(kept(area));
    metres = kept;
  }
  const cv::Rect bounds = depthBounds(metres);  // the pixels that hold depth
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

#include "marvis_tracking/face_detector.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <stdexcept>

namespace marvis_tracking {

FaceDetector::FaceDetector(const FaceDetectorParams& params) : params_(params) {
  if (params_.downscale <= 0.0 || params_.downscale > 1.0)
    throw std::invalid_argument("face detector: downscale must lie in (0, 1]");
  if (!cascade_.load(params_.cascade_path))
    throw std::runtime_error("face detector: cannot load Haar cascade '" + params_.cascade_path +
                             "' (install opencv-data or set the cascade path)");
}

std::optional<cv::Rect> FaceDetector::detect(const cv::Mat& image, bool is_bgr) {
  if (image.empty()) return std::nullopt;
  cv::Mat grey;
  if (image.channels() == 1)
    grey = image;
  else if (image.channels() == 3)
    cv::cvtColor(image, grey, is_bgr ? cv::COLOR_BGR2GRAY : cv::COLOR_RGB2GRAY);
  else
    throw std::invalid_argument("face detector: expected 1 or 3 channels");
  if (grey.depth() != CV_8U) throw std::invalid_argument("face detector: expected 8-bit image");

  const cv::Rect whole(0, 0, grey.cols, grey.rows);
  std::optional<cv::Rect> face;
  if (last_face_ && misses_ > params_.forget_after) reset();
  if (last_face_) {
    // Near the last face, at about its size: a fraction of the full search's cost.
    const cv::Rect& f = *last_face_;
    const int mx = static_cast<int>(f.width * params_.search_margin);
    const int my = static_cast<int>(f.height * params_.search_margin);
    const int side = std::max(f.width, f.height);
    face = detectIn(grey, cv::Rect(f.x - mx, f.y - my, f.width + 2 * mx, f.height + 2 * my) & whole,
                    static_cast<int>(side / params_.size_range), static_cast<int>(side * params_.size_range));
  }
  // The whole image: without a last face, or now and then while it is missed.
  if (!face && (!last_face_ || (misses_ + 1) % std::max(1, params_.full_search_period) == 0))
    face = detectIn(grey, whole, params_.min_face_px, 0);
  if (face) {
    last_face_ = face;
    misses_ = 0;
  } else if (last_face_) {
    ++misses_;
  }
  return face;
}

std::optional<cv::Rect> FaceDetector::detectIn(const cv::Mat& grey, const cv::Rect& window, int min_face,
                                               int max_face) {
  min_face = std::max(min_face, params_.min_face_px);
  if (window.width < min_face || window.height < min_face) return std::nullopt;
  cv::Mat small;
  cv::resize(grey(window), small, cv::Size(), params_.downscale, params_.downscale, cv::INTER_AREA);
  cv::equalizeHist(small, small);
  const int min_side = std::max(1, static_cast<int>(min_face * params_.downscale));
  const int max_side = max_face > 0 ? std::max(min_side, static_cast<int>(max_face * params_.downscale)) : 0;
  std::vector<cv::Rect> faces;
  std::vector<int> votes;  // neighbouring raw detections merged into each face
  cascade_.detectMultiScale(small, faces, votes, params_.scale_factor, params_.min_neighbors, 0,
                            cv::Size(min_side, min_side), cv::Size(max_side, max_side));
  if (faces.empty()) return std::nullopt;
  // The best-supported face wins; false positives gather fewer raw detections.
  std::size_t best_index = 0;
  for (std::size_t i = 1; i < faces.size(); ++i)
    if (votes[i] > votes[best_index] ||
        (votes[i] == votes[best_index] && faces[i].area() > faces[best_index].area()))
      best_index = i;
  const cv::Rect* best = &faces[best_index];
  const double up = 1.0 / params_.downscale;
  return cv::Rect(window.x + static_cast<int>(best->x * up), window.y + static_cast<int>(best->y * up),
                  static_cast<int>(best->width * up), static_cast<int>(best->height * up));
}

}  // namespace marvis_tracking

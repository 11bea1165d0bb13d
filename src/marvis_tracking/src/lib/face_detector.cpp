#include "marvis_tracking/face_detector.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace marvis_tracking {

const char* toString(Contrast contrast) {
  switch (contrast) {
    case Contrast::None:
      return "none";
    case Contrast::EqualizeHist:
      return "equalizeHist";
    case Contrast::LocalNormalize:
      return "local normalisation";
  }
  return "?";
}

FaceDetector::FaceDetector(const FaceDetectorParams& params) : params_(params) {
  if (!(params_.size_range >= 1.0) || !(params_.size_range_followed >= 1.0))
    throw std::invalid_argument("face detector: size_range and size_range_followed must be at least 1");
  if (!(params_.search_margin >= 0) || !(params_.search_margin_followed >= 0))
    throw std::invalid_argument("face detector: search_margin and search_margin_followed must not be negative");
  if (params_.downscale <= 0.0 || params_.downscale > 1.0)
    throw std::invalid_argument("face detector: downscale must lie in (0, 1]");
  if (!(params_.normalize_sigma > 0)) throw std::invalid_argument("face detector: normalize_sigma must be positive");
  std::vector<DetectorStage> all{{params_.cascade_path, params_.contrast, params_.min_neighbors}};
  all.insert(all.end(), params_.fallbacks.begin(), params_.fallbacks.end());
  for (const DetectorStage& s : all) {
    Stage stage;
    stage.contrast = s.contrast;
    stage.min_neighbors = s.min_neighbors;
    if (s.min_neighbors < 1) throw std::invalid_argument("face detector: min_neighbors must be at least 1");
    if (!stage.cascade.load(s.cascade_path))
      throw std::runtime_error("face detector: cannot load cascade '" + s.cascade_path +
                               "' (install opencv-data or set the cascade path)");
    stages_.push_back(std::move(stage));
  }
}

std::optional<cv::Rect> FaceDetector::detect(const cv::Mat& image, bool is_bgr, const cv::Rect& search_region,
                                             bool head_tracked) {
  if (image.empty()) return std::nullopt;
  cv::Mat grey;
  if (image.channels() == 1)
    grey = image;
  else if (image.channels() == 3)
    cv::cvtColor(image, grey, is_bgr ? cv::COLOR_BGR2GRAY : cv::COLOR_RGB2GRAY);
  else
    throw std::invalid_argument("face detector: expected 1 or 3 channels");
  if (grey.depth() != CV_8U) throw std::invalid_argument("face detector: expected 8-bit image");

  const cv::Rect image_rect(0, 0, grey.cols, grey.rows);
  const cv::Rect whole = search_region.empty() ? image_rect : search_region & image_rect;
  std::optional<cv::Rect> face;
  if (last_face_ && misses_ > params_.forget_after) reset();
  if (last_face_) {
    // Near the last face, at about its size, first with the stage that found it: a fraction
    // of the full search's cost.
    const cv::Rect& f = *last_face_;
    const bool followed = head_tracked && misses_ == 0;
    const double margin = followed ? params_.search_margin_followed : params_.search_margin;
    const int mx = static_cast<int>(f.width * margin);
    const int my = static_cast<int>(f.height * margin);
    const int side = std::max(f.width, f.height);
    const double range = followed ? params_.size_range_followed : params_.size_range;
    // While the face stays missed (a profile view) only that stage is tried here; the other
    // stages get their turn in the periodic whole-image search.
    face = detectIn(grey, cv::Rect(f.x - mx, f.y - my, f.width + 2 * mx, f.height + 2 * my) & image_rect,
                    static_cast<int>(side / range), static_cast<int>(side * range), std::size_t(last_stage_),
                    misses_ > 0 ? 1 : stages_.size());
  }
  // The whole image, the seed's cascade first: without a last face, or now and then while
  // it is missed.
  if (!face && (!last_face_ || (misses_ + 1) % std::max(1, params_.full_search_period) == 0))
    face = detectIn(grey, whole, params_.min_face_px, 0, 0, stages_.size());
  if (face) {
    last_face_ = face;
    misses_ = 0;
  } else if (last_face_) {
    ++misses_;
  }
  return face;
}

cv::Mat FaceDetector::prepared(const cv::Mat& small, Contrast contrast) const {
  cv::Mat out;
  switch (contrast) {
    case Contrast::None:
      return small;
    case Contrast::EqualizeHist:
      cv::equalizeHist(small, out);
      return out;
    case Contrast::LocalNormalize: {
      // A face under a bright sky or a strong window keeps its local structure but loses
      // global contrast; dividing by the local spread restores it wherever it is.
      cv::Mat f, mean, dev;
      small.convertTo(f, CV_32F);
      cv::GaussianBlur(f, mean, cv::Size(), params_.normalize_sigma);
      f -= mean;
      cv::GaussianBlur(f.mul(f), dev, cv::Size(), params_.normalize_sigma);
      cv::sqrt(dev, dev);
      dev += 4.0;  // grey levels: flat regions stay flat instead of amplifying noise
      cv::divide(f, dev, f, 48.0);
      f.convertTo(out, CV_8U, 1.0, 128.0);
      return out;
    }
  }
  return small;
}

std::optional<cv::Rect> FaceDetector::detectIn(const cv::Mat& grey, const cv::Rect& requested, int min_face,
                                               int max_face, std::size_t first_stage, std::size_t stage_count) {
  // Windows start on the downscaled image's pixel grid, so that a window sees the pixels the
  // whole image would (the cascades' marginal detections flip with a one-pixel shift).
  const int grid = std::max(1, static_cast<int>(std::lround(1.0 / params_.downscale)));
  const cv::Rect window = cv::Rect(requested.x - requested.x % grid, requested.y - requested.y % grid,
                                   requested.width + requested.x % grid, requested.height + requested.y % grid);
  min_face = std::max(min_face, params_.min_face_px);
  if (window.width < min_face || window.height < min_face) return std::nullopt;
  cv::Mat small;
  cv::resize(grey(window), small, cv::Size(), params_.downscale, params_.downscale, cv::INTER_AREA);
  const int min_side = std::max(1, static_cast<int>(min_face * params_.downscale));
  const int max_side = max_face > 0 ? std::max(min_side, static_cast<int>(max_face * params_.downscale)) : 0;
  std::vector<cv::Rect> faces;
  std::vector<int> votes;  // neighbouring raw detections merged into each face
  for (std::size_t k = 0; k < std::min(stage_count, stages_.size()) && faces.empty(); ++k) {
    const std::size_t s = (first_stage + k) % stages_.size();
    stages_[s].cascade.detectMultiScale(prepared(small, stages_[s].contrast), faces, votes, params_.scale_factor,
                                        stages_[s].min_neighbors, 0, cv::Size(min_side, min_side),
                                        cv::Size(max_side, max_side));
    if (!faces.empty()) last_stage_ = int(s);
  }
  if (faces.empty()) return std::nullopt;
  // The best-supported face wins; false positives gather fewer raw detections.
  std::size_t best_index = 0;
  for (std::size_t i = 1; i < faces.size(); ++i)
    if (votes[i] > votes[best_index] || (votes[i] == votes[best_index] && faces[i].area() > faces[best_index].area()))
      best_index = i;
  const cv::Rect* best = &faces[best_index];
  const double up = 1.0 / params_.downscale;
  return cv::Rect(window.x + static_cast<int>(best->x * up), window.y + static_cast<int>(best->y * up),
                  static_cast<int>(best->width * up), static_cast<int>(best->height * up));
}

}  // namespace marvis_tracking

// Viola-Jones face detection (OpenCV Haar cascade), kept cheap: the image is downscaled
// and, once a face was found, only a window around the last face is searched.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/objdetect.hpp>

#include <optional>
#include <string>

namespace marvis_tracking {

struct FaceDetectorParams {
  std::string cascade_path =
      "/usr/share/opencv4/haarcascades/haarcascade_frontalface_default.xml";
  double downscale = 0.5;        // detection runs on the image scaled by this factor
  double scale_factor = 1.1;     // cascade pyramid step
  int min_neighbors = 4;         // cascade grouping threshold
  int min_face_px = 40;          // smallest face side in full-resolution pixels
  double search_margin = 0.5;    // search window = last face grown by this fraction per side
  // Near the last face only faces of 1/size_range to size_range times its side are searched.
  double size_range = 1.6;
  // While the last face is missed (a profile view while scanning), the whole image is
  // searched only every full_search_period-th frame, for up to forget_after frames.
  int full_search_period = 5;
  int forget_after = 60;
};

class FaceDetector {
 public:
  // Throws std::runtime_error with the path when the cascade cannot be loaded.
  explicit FaceDetector(const FaceDetectorParams& params = {});

  // Returns the best-supported face in full-resolution pixel coordinates, or nothing.
  // Accepts 8-bit grey, RGB or BGR images (is_bgr tells the channel order).
  std::optional<cv::Rect> detect(const cv::Mat& image, bool is_bgr = false);

  // Forget the last face, so that the next call searches the whole image.
  void reset() {
    last_face_.reset();
    misses_ = 0;
  }

  const FaceDetectorParams& params() const { return params_; }

 private:
  // Faces with sides in [min_side, max_side] full-resolution pixels (0: no upper bound).
  std::optional<cv::Rect> detectIn(const cv::Mat& grey, const cv::Rect& window, int min_side, int max_side);

  FaceDetectorParams params_;
  cv::CascadeClassifier cascade_;
  std::optional<cv::Rect> last_face_;  // the last face found
  int misses_ = 0;                     // frames since it was found
};

}  // namespace marvis_tracking

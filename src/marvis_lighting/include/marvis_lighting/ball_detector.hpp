// Finding the mirror ball in a webcam image: Hough circles on the grey image, refined by a
// least-squares circle fit to the edge points near the Hough circle, and tracked across
// frames (the search starts near the last ball). Also the w x w crop the SH tables expect.
#pragma once

#include <opencv2/core.hpp>

#include <optional>

namespace marvis_lighting {

struct Circle {
  double x = 0, y = 0, radius = 0;  // pixel-centre coordinates (pixel (0,0) centred at 0,0)
};

struct BallDetectorParams {
  double min_radius_frac = 0.08;  // of the image's smaller side
  double max_radius_frac = 0.48;
  double canny_high = 100;        // Hough's internal Canny threshold
  double accumulator = 30;        // Hough accumulator threshold (lower finds more circles)
  double track_margin = 0.25;     // search window around the last ball, fraction of its radius
};

class BallDetector {
 public:
  explicit BallDetector(const BallDetectorParams& params = {}) : params_(params) {}

  // The ball in an 8-bit RGB/BGR or grey image, or nothing.
  std::optional<Circle> detect(const cv::Mat& image);
  void reset() { last_.reset(); }

 private:
  std::optional<Circle> houghIn(const cv::Mat& grey, const cv::Rect& window, double rmin, double rmax) const;
  BallDetectorParams params_;
  std::optional<Circle> last_;
};

// Least-squares circle through the strong edge points within `band` pixels of `guess`.
Circle refineCircle(const cv::Mat& grey, const Circle& guess, double band = 4.0);

// The ball's w x w bounding square, resampled (area-averaged when shrinking) so that crop
// pixel (x, y) has normalised coordinates ((2x + 1) / w - 1, (2y + 1) / w - 1) on the ball.
// Pixels outside the image are black. Same type as the input.
cv::Mat cropBall(const cv::Mat& image, const Circle& ball, int w);

}  // namespace marvis_lighting

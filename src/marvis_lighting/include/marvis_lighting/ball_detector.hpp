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
  double canny_high = 100;     // Hough's internal Canny threshold
  double accumulator = 30;     // Hough accumulator threshold (lower finds more circles)
  double track_margin = 0.25;  // search window around the last ball, fraction of its radius
  double gamma = 2.2;          // the image's encoding, to place the outline at half coverage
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

// The ball's outline near `guess` (an 8-bit grey or RGB image): on 256 rays from its
// centre, the outermost step within inner..outer radii in any channel, to a fraction of a
// pixel, fitted with a circle (outliers dropped). The edge is where the ball covers half a
// pixel, in linear values (the image's encoding `gamma`). Each ray's sample is the mean over
// `across` pixels each side of it (a first, coarse pass can take fewer). Returns `guess` when
// too few rays find it.
Circle fitOutline(const cv::Mat& image, const Circle& guess, double gamma = 2.2, double inner = 0.7,
                  double outer = 1.35, int across = 3);
// Least-squares circle through the strong edge points within `band` pixels of `guess`.
Circle refineCircle(const cv::Mat& grey, const Circle& guess, double band = 4.0);

// The ball's w x w bounding square, resampled so that crop pixel (x, y) has normalised
// coordinates ((2x + 1) / w - 1, (2y + 1) / w - 1) on the ball and is the exact area average
// of the image over its footprint. Pixels outside the image are black. 8-bit or float, same
// type as the input.
cv::Mat cropBall(const cv::Mat& image, const Circle& ball, int w);

}  // namespace marvis_lighting

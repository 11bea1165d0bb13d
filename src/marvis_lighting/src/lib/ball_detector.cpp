#include "marvis_lighting/ball_detector.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace marvis_lighting {
namespace {

cv::Mat toGrey(const cv::Mat& image) {
  if (image.depth() != CV_8U) throw std::invalid_argument("ball detector: expected an 8-bit image");
  cv::Mat grey;
  if (image.channels() == 3) cv::cvtColor(image, grey, cv::COLOR_RGB2GRAY);
  else if (image.channels() == 1) grey = image;
  else throw std::invalid_argument("ball detector: expected 1 or 3 channels");
  return grey;
}

}  // namespace

std::optional<Circle> BallDetector::houghIn(const cv::Mat& grey, const cv::Rect& window, double rmin,
                                            double rmax) const {
  cv::Mat roi;
  cv::medianBlur(grey(window), roi, 5);
  std::vector<cv::Vec3f> circles;
  cv::HoughCircles(roi, circles, cv::HOUGH_GRADIENT, 1.5, std::max(roi.rows, roi.cols), params_.canny_high,
                   params_.accumulator, int(rmin), int(rmax));
  if (circles.empty()) return std::nullopt;
  const cv::Vec3f& c = circles.front();  // the best-supported circle
  return Circle{c[0] + window.x, c[1] + window.y, c[2]};
}

std::optional<Circle> BallDetector::detect(const cv::Mat& image) {
  if (image.empty()) return std::nullopt;
  const cv::Mat grey = toGrey(image);
  const double side = std::min(grey.cols, grey.rows);
  std::optional<Circle> found;
  if (last_) {
    const double m = last_->radius * (1 + params_.track_margin);
    const cv::Rect window = cv::Rect(int(last_->x - m), int(last_->y - m), int(2 * m), int(2 * m)) &
                            cv::Rect(0, 0, grey.cols, grey.rows);
    if (window.area() > 0)
      found = houghIn(grey, window, last_->radius * (1 - params_.track_margin), last_->radius * (1 + params_.track_margin));
  }
  if (!found) found = houghIn(grey, cv::Rect(0, 0, grey.cols, grey.rows), params_.min_radius_frac * side,
                              params_.max_radius_frac * side);
  if (found) found = refineCircle(grey, *found);
  last_ = found;
  return found;
}

Circle refineCircle(const cv::Mat& grey, const Circle& guess, double band) {
  // Gradient magnitude; edge points = local strong gradients in the band around the guess.
  cv::Mat gx, gy, mag;
  cv::Sobel(grey, gx, CV_32F, 1, 0);
  cv::Sobel(grey, gy, CV_32F, 0, 1);
  cv::magnitude(gx, gy, mag);
  double max_mag = 0;
  cv::minMaxLoc(mag, nullptr, &max_mag);
  // Algebraic (Kasa) fit: x^2 + y^2 + D x + E y + F = 0, weighted by gradient strength.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int used = 0;
  const int x0 = std::max(0, int(guess.x - guess.radius - band)), x1 = std::min(grey.cols - 1, int(guess.x + guess.radius + band));
  const int y0 = std::max(0, int(guess.y - guess.radius - band)), y1 = std::min(grey.rows - 1, int(guess.y + guess.radius + band));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const double r = std::hypot(x - guess.x, y - guess.y);
      const float m = mag.at<float>(y, x);
      if (std::abs(r - guess.radius) > band || m < 0.25 * max_mag) continue;
      // Only gradients pointing along the radius belong to the ball's outline.
      const double radial = (gx.at<float>(y, x) * (x - guess.x) + gy.at<float>(y, x) * (y - guess.y)) / (m * r + 1e-9);
      if (std::abs(radial) < 0.8) continue;
      const Eigen::Vector3d row(x, y, 1.0);
      A += m * row * row.transpose();
      b += m * row * -(double(x) * x + double(y) * y);
      ++used;
    }
  if (used < 20) return guess;
  const Eigen::Vector3d s = A.ldlt().solve(b);
  Circle c{-s(0) / 2, -s(1) / 2, 0};
  const double r2 = c.x * c.x + c.y * c.y - s(2);
  if (!(r2 > 0) || std::hypot(c.x - guess.x, c.y - guess.y) > band) return guess;
  c.radius = std::sqrt(r2);
  // The fitted outline is the edge's middle, half a pixel inside the ball's last lit pixel.
  return std::abs(c.radius - guess.radius) <= band ? c : guess;
}

cv::Mat cropBall(const cv::Mat& image, const Circle& ball, int w) {
  if (w < 2 || ball.radius <= 0) throw std::invalid_argument("cropBall: bad size or circle");
  const double scale = 2.0 * ball.radius / w;  // image pixels per crop pixel
  cv::Mat source = image;
  if (scale > 1.5) {  // shrink by area first so that every image pixel counts
    const double f = 1.0 / scale;
    cv::resize(image, source, cv::Size(), f, f, cv::INTER_AREA);
  }
  const double s = double(source.cols) / image.cols;
  // Crop pixel x centre -> image coordinate ball.x + (x - (w - 1) / 2) * scale, in source units.
  const double k = scale * s;
  const double tx = (ball.x + 0.5) * s - 0.5 - (w - 1) / 2.0 * k;
  const double ty = (ball.y + 0.5) * s - 0.5 - (w - 1) / 2.0 * k;
  const cv::Matx23d M(k, 0, tx, 0, k, ty);
  cv::Mat out;
  cv::warpAffine(source, out, M, cv::Size(w, w), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT,
                 cv::Scalar::all(0));
  return out;
}

}  // namespace marvis_lighting

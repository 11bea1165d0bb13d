#include "marvis_lighting/ball_detector.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace marvis_lighting {
namespace {

cv::Mat toGrey(const cv::Mat& image) {
  if (image.depth() != CV_8U) throw std::invalid_argument("ball detector: expected an 8-bit image");
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_RGB2GRAY);
  else if (image.channels() == 1)
    grey = image;
  else
    throw std::invalid_argument("ball detector: expected 1 or 3 channels");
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
    const cv::Rect window =
        cv::Rect(int(last_->x - m), int(last_->y - m), int(2 * m), int(2 * m)) & cv::Rect(0, 0, grey.cols, grey.rows);
    if (window.area() > 0)
      found =
          houghIn(grey, window, last_->radius * (1 - params_.track_margin), last_->radius * (1 + params_.track_margin));
  }
  if (!found)
    found = houghIn(grey, cv::Rect(0, 0, grey.cols, grey.rows), params_.min_radius_frac * side,
                    params_.max_radius_frac * side);
  // Twice: the second pass casts its rays from the corrected centre, over a narrower band.
  if (found)
    found = fitOutline(image, fitOutline(image, *found, params_.gamma, 0.7, 1.35, 1), params_.gamma, 0.9, 1.12);
  last_ = found;
  return found;
}

namespace {

// Bilinear sample of every channel of an 8-bit image (up to 3 channels), added to `value` and,
// through `lut`, to `linear`.
void addBilinear(const cv::Mat& image, double x, double y, const std::array<double, 256>& lut, cv::Vec3d& value,
                 cv::Vec3d& linear) {
  const int x0 = int(std::floor(x)), y0 = int(std::floor(y)), cn = image.channels();
  const double fx = x - x0, fy = y - y0;
  const double w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
  const uchar* row0 = image.ptr<uchar>(y0) + x0 * cn;
  const uchar* row1 = image.ptr<uchar>(y0 + 1) + x0 * cn;
  for (int c = 0; c < cn; ++c) {
    const uchar a = row0[c], b = row0[cn + c], d = row1[c], e = row1[cn + c];
    value[c] += w00 * a + w10 * b + w01 * d + w11 * e;
    linear[c] += w00 * lut[a] + w10 * lut[b] + w01 * lut[d] + w11 * lut[e];
  }
}

// Where the ray from `centre` along `dir` leaves the ball, between radii r0 and r1, to a
// fraction of a pixel; nothing when the ray leaves the image or finds no edge. Beyond the
// ball lies only the background (the ray's outer end): walking inwards, the edge is where
// the profile first departs from it in any channel (the rim may match the background in
// grey and differ in colour), placed where the ball covers half the pixel: the half-way
// crossing, in linear values, between the background and the ball just inside.
std::optional<double> outermostStep(const cv::Mat& image, const Eigen::Vector2d& centre, const Eigen::Vector2d& dir,
                                    double r0, double r1, const std::array<double, 256>& to_linear, int across_px) {
  constexpr double kStep = 0.25;
  constexpr int kPixel = 4;  // samples per pixel
  const int n = int((r1 - r0) / kStep) + 1;
  std::vector<cv::Vec3d> profile(n), linear(n);
  // Each sample is the mean of a short tangential line across the ray: sensor noise averages
  // out (noise 0.4 % of full scale had moved the outline by 5 px; a radial blur moves the
  // half-way point outwards), while the curved edge moves by only offset^2 / 2r (0.04 px at
  // 3 px and r = 112). Seven samples rather than three: the test for a second step inside the
  // rim compares crossings a pixel apart, and with three, noise decided it on a probe webcam's
  // frames (uffizi's outline 0.56 px short in a bracket's longest exposure, 0.12 px with seven).
  const Eigen::Vector2d across(-dir.y(), dir.x());
  auto at = [&](int i, int j) { return Eigen::Vector2d(centre + (r0 + i * kStep) * dir + double(j) * across); };
  auto outside = [&](const Eigen::Vector2d& p) {
    return p.x() < 0 || p.y() < 0 || p.x() >= image.cols - 1 || p.y() >= image.rows - 1;
  };
  // The samples cover a convex strip: it lies in the image when its four corners do. The ray
  // is then sampled from the outside in, only as far as the edge needs (about half of it).
  if (outside(at(0, -across_px)) || outside(at(0, across_px)) || outside(at(n - 1, -across_px)) ||
      outside(at(n - 1, across_px)))
    return std::nullopt;
  auto sample = [&](int i) {
    profile[i] = linear[i] = cv::Vec3d(0, 0, 0);
    for (int j = -across_px; j <= across_px; ++j) {
      const Eigen::Vector2d p = at(i, j);
      if (outside(p)) return false;
      addBilinear(image, p.x(), p.y(), to_linear, profile[i], linear[i]);
    }
    profile[i] /= double(2 * across_px + 1);
    linear[i] /= double(2 * across_px + 1);
    return true;
  };
  // Background: mean and spread of the outer sixth of the ray.
  const int outer = n - n / 6;
  for (int i = n - 1; i >= outer; --i)
    if (!sample(i)) return std::nullopt;
  cv::Vec3d bg(0, 0, 0);
  for (int i = outer; i < n; ++i) bg += profile[i] / double(n - outer);
  double spread = 0;
  for (int i = outer; i < n; ++i) spread = std::max(spread, cv::norm(profile[i] - bg, cv::NORM_INF));
  const double tolerance = std::max(2.0, 1.5 * spread);  // levels
  int first = -1;                                        // outermost sample that is not background
  for (int i = outer - 1; i >= 0 && first < 0; --i) {
    if (!sample(i)) return std::nullopt;
    if (cv::norm(profile[i] - bg, cv::NORM_INF) > tolerance) first = i;
  }
  if (first < 2 * kPixel) return std::nullopt;
  for (int i = first - 1; i >= first - 2 * kPixel; --i)  // the ball's values just inside the edge
    if (!sample(i)) return std::nullopt;
  // The ball's value two pixels inside (clear of the pixel the edge crosses, which `first`
  // may lie a pixel beyond); the channel that differs most; its half-way crossing.
  // Too faint a step is where the ball's content first differs, not its edge: no point.
  if (cv::norm(profile[first - 2 * kPixel] - bg, cv::NORM_INF) < 3 * tolerance) return std::nullopt;
  const cv::Vec3d bg_linear = linear[n - 1];
  // The half-way crossing between the background and the ball's value `depth` samples inside
  // `first`, in the channel that differs most there.
  auto crossing = [&](int depth) -> double {
    const cv::Vec3d inside = linear[first - depth];
    int c = 0;
    for (int k = 1; k < image.channels(); ++k)
      if (std::abs(inside[k] - bg_linear[k]) > std::abs(inside[c] - bg_linear[c])) c = k;
    const double half = 0.5 * (inside[c] + bg_linear[c]);
    for (int i = std::min(first + kPixel, n - 1); i > first - depth; --i) {
      const double a = linear[i - 1][c] - half, b = linear[i][c] - half;
      if (a == b || (a > 0) == (b > 0) && b != 0) continue;
      return i - 1 + a / (a - b);
    }
    return first;
  };
  // Where the rim reflects something close to the background, the ball's edge is a faint step,
  // and a bright reflection just inside it a second step: measured against the value two pixels
  // in, the half-way crossing falls on that inner step (1-2 px inside on most of uffizi's rays,
  // its outline 0.7 px short). So it is also taken against the value 3/4 px in: when that
  // crossing lies more than a pixel further out, the outer step is the edge. On a clean edge the
  // two agree within a pixel (the nearer value may still be in the edge's pixel) and the deeper
  // one is kept. A faint band narrower than about a pixel still reads as one step.
  const double far = crossing(2 * kPixel), near = crossing(3);
  return r0 + (near - far > kPixel ? near : far) * kStep;
}

// Algebraic (Kasa) least-squares circle.
Circle kasaFit(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector3d row(p.x(), p.y(), 1.0);
    A += row * row.transpose();
    b -= row * p.squaredNorm();
  }
  const Eigen::Vector3d s = A.ldlt().solve(b);
  Circle c{-s(0) / 2, -s(1) / 2, 0};
  c.radius = std::sqrt(std::max(0.0, c.x * c.x + c.y * c.y - s(2)));
  return c;
}

}  // namespace

Circle fitOutline(const cv::Mat& image, const Circle& guess, double gamma, double inner, double outer, int across) {
  if (image.depth() != CV_8U || image.channels() > 3)
    throw std::invalid_argument("fitOutline: expected 8-bit, 1-3 channels");
  std::array<double, 256> to_linear;
  for (int v = 0; v < 256; ++v) to_linear[v] = std::pow(v / 255.0, gamma);
  // Hough may lock onto a circle inside the ball (a window's arc in the reflection); beyond
  // the ball's edge lies only the background, so the outermost step on each ray is the edge.
  constexpr int kRays = 256;
  std::vector<Eigen::Vector2d> pts;
  const Eigen::Vector2d centre(guess.x, guess.y);
  for (int k = 0; k < kRays; ++k) {
    const Eigen::Vector2d dir(std::cos(2 * M_PI * k / kRays), std::sin(2 * M_PI * k / kRays));
    if (const auto r = outermostStep(image, centre, dir, inner * guess.radius, outer * guess.radius, to_linear, across))
      pts.push_back(centre + *r * dir);
  }
  if (pts.size() < kRays / 4) return guess;
  // Start from the median radius about the guessed centre (robust to rays that took an edge
  // inside the ball), then refit without the points far from the circle.
  Circle c = guess;
  {
    std::vector<double> r;
    for (const auto& p : pts) r.push_back(std::hypot(p.x() - c.x, p.y() - c.y));
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    c.radius = r[r.size() / 2];
  }
  for (int round = 0; round < 4; ++round) {
    std::vector<double> residual;
    for (const auto& p : pts) residual.push_back(std::abs(std::hypot(p.x() - c.x, p.y() - c.y) - c.radius));
    std::vector<double> sorted = residual;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = std::max(round < 2 ? 2.0 : 0.5, 3.0 * sorted[sorted.size() / 2]);
    std::vector<Eigen::Vector2d> kept;
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (residual[i] <= limit) kept.push_back(pts[i]);
    if (kept.size() < kRays / 4) break;
    pts.swap(kept);
    c = kasaFit(pts);
  }
  return c;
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
  const int x0 = std::max(0, int(guess.x - guess.radius - band)),
            x1 = std::min(grey.cols - 1, int(guess.x + guess.radius + band));
  const int y0 = std::max(0, int(guess.y - guess.radius - band)),
            y1 = std::min(grey.rows - 1, int(guess.y + guess.radius + band));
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

namespace {

// Overlap of crop pixel k's footprint [X - s/2, X + s/2] (X = centre + (k - (w - 1) / 2) s)
// with each image pixel [i - 0.5, i + 0.5], as a share of the footprint.
struct Tap {
  int index;
  float weight;
};
std::vector<std::vector<Tap>> boxTaps(double centre, double s, int w, int size) {
  std::vector<std::vector<Tap>> taps(w);
  for (int k = 0; k < w; ++k) {
    const double lo = centre + (k - (w - 1) / 2.0) * s - s / 2, hi = lo + s;
    for (int i = std::max(0, int(std::floor(lo + 0.5))); i <= std::min(size - 1, int(std::floor(hi + 0.5))); ++i) {
      const double overlap = std::min(hi, i + 0.5) - std::max(lo, i - 0.5);
      if (overlap > 0) taps[k].push_back({i, float(overlap / s)});
    }
  }
  return taps;
}

template <typename T>
void boxResample(const cv::Mat& image, const std::vector<std::vector<Tap>>& tx, const std::vector<std::vector<Tap>>& ty,
                 cv::Mat& out) {
  const int cn = image.channels(), w = out.cols;
  std::vector<float> acc(std::size_t(w) * cn);
  for (int y = 0; y < w; ++y) {
    std::fill(acc.begin(), acc.end(), 0.f);
    for (const Tap& ry : ty[y]) {
      const T* row = image.ptr<T>(ry.index);
      for (int x = 0; x < w; ++x)
        for (const Tap& rx : tx[x])
          for (int c = 0; c < cn; ++c) acc[x * cn + c] += ry.weight * rx.weight * float(row[rx.index * cn + c]);
    }
    T* dst = out.ptr<T>(y);
    for (int i = 0; i < w * cn; ++i) dst[i] = cv::saturate_cast<T>(acc[i]);
  }
}

}  // namespace

cv::Mat cropBall(const cv::Mat& image, const Circle& ball, int w) {
  if (w < 2 || ball.radius <= 0) throw std::invalid_argument("cropBall: bad size or circle");
  if (image.depth() != CV_8U && image.depth() != CV_32F)
    throw std::invalid_argument("cropBall: expected 8-bit or float");
  // Each crop pixel is the exact area average of the image over its footprint (image pixels
  // taken as constant squares): no second interpolation blurs the rim, whose pixels carry
  // much of the sphere (the tables assume a crop pixel averages its own footprint only).
  const double s = 2.0 * ball.radius / w;  // image pixels per crop pixel
  const auto tx = boxTaps(ball.x, s, w, image.cols), ty = boxTaps(ball.y, s, w, image.rows);
  cv::Mat out(w, w, image.type());
  if (image.depth() == CV_8U)
    boxResample<unsigned char>(image, tx, ty, out);
  else
    boxResample<float>(image, tx, ty, out);
  return out;
}

}  // namespace marvis_lighting

#include "marvis_lighting/hdr_bracket.hpp"

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace marvis_lighting {

ResponseCurve ResponseCurve::fromGamma(double gamma) {
  ResponseCurve r;
  for (int v = 0; v < 256; ++v) r.inverse[v].fill(float(std::pow(v / 255.0, gamma)));
  return r;
}

ResponseCurve ResponseCurve::calibrate(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures) {
  const std::string why = checkBracket(frames, exposures);
  if (!why.empty()) throw std::invalid_argument("cannot recover the camera response: " + why);
  std::vector<float> times(exposures.begin(), exposures.end());
  cv::Mat curve;  // 256 x 1, CV_32FC3: exp(g(z)), g(128) = 0
  cv::createCalibrateDebevec(150, 10.0f, false)->process(frames, curve, times);
  ResponseCurve r;
  for (int v = 0; v < 256; ++v)
    for (int c = 0; c < 3; ++c) r.inverse[v][c] = curve.at<cv::Vec3f>(v, 0)[c];
  // The curve is known up to a scale per channel; g's ends carry no data (weight 0) and
  // follow the smoothness term, so the scale is fixed where the data are: g's slope over the
  // top of the well-exposed range, extrapolated to 255, puts saturation at 1. A curve must
  // not decrease (noise can make its ends wiggle).
  for (int c = 0; c < 3; ++c) {
    const int a = 200, b = 240;
    const double slope = (std::log(r.inverse[b][c]) - std::log(r.inverse[a][c])) / (std::log(b) - std::log(a));
    const double at_255 = std::log(r.inverse[b][c]) + slope * (std::log(255.0) - std::log(double(b)));
    const float scale = float(std::exp(-at_255));
    for (int v = 0; v < 256; ++v) r.inverse[v][c] *= scale;
    r.inverse[0][c] = 0;
    for (int v = 1; v < 256; ++v) r.inverse[v][c] = std::max(r.inverse[v][c], r.inverse[v - 1][c]);
  }
  return r;
}

void ResponseCurve::save(const std::string& path) const {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write camera response file '" + path + "'");
  out.precision(9);
  for (const auto& v : inverse) out << v[0] << ' ' << v[1] << ' ' << v[2] << '\n';
  if (!out) throw std::runtime_error("cannot write camera response file '" + path + "'");
}

ResponseCurve ResponseCurve::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open camera response file '" + path + "'");
  const std::string bad =
      "camera response file '" + path + "' needs 256 lines of one or three numbers (8-bit value -> linear)";
  ResponseCurve r;
  std::string line;
  for (int v = 0; v < 256; ++v) {
    if (!std::getline(in, line)) throw std::runtime_error(bad + "; it has " + std::to_string(v));
    std::istringstream fields(line);
    std::vector<float> x;
    for (float f; fields >> f;) x.push_back(f);
    if (x.size() == 1) x.assign(3, x[0]);
    if (x.size() != 3 || !fields.eof())
      throw std::runtime_error(bad + "; line " + std::to_string(v + 1) + " is '" + line + "'");
    for (int c = 0; c < 3; ++c) {
      if (!std::isfinite(x[c]) || x[c] < 0)  // a negative exposure would merge to negative radiance
        throw std::runtime_error(bad + "; line " + std::to_string(v + 1) + " is negative or not finite");
      if (v > 0 && x[c] < r.inverse[v - 1][c])
        throw std::runtime_error("camera response file '" + path + "' must not decrease (line " +
                                 std::to_string(v + 1) + ")");
      r.inverse[v][c] = x[c];
    }
  }
  for (int c = 0; c < 3; ++c)
    if (!(r.inverse[255][c] > 0))
      throw std::runtime_error("camera response file '" + path + "' never rises above 0 (channel " + std::to_string(c) +
                               ")");
  return r;
}

std::string checkBracket(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures, int expected) {
  if (frames.empty()) return "the bracket has no frames";
  if (frames.size() != exposures.size())
    return "the bracket has " + std::to_string(frames.size()) + " frames but " + std::to_string(exposures.size()) +
           " exposures";
  if (expected > 0 && int(frames.size()) != expected)
    return "missing exposure: the bracket has " + std::to_string(frames.size()) + " of " + std::to_string(expected) +
           " frames";
  std::set<double> distinct;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    if (frames[k].empty() || frames[k].type() != CV_8UC3)
      return "bracket frame " + std::to_string(k) + " is not 8-bit RGB";
    if (frames[k].size() != frames[0].size()) return "the bracket's frames differ in size";
    if (!std::isfinite(exposures[k]) || exposures[k] <= 0)
      return "bracket frame " + std::to_string(k) + " has exposure " + std::to_string(exposures[k]) + " (must be > 0)";
    distinct.insert(exposures[k]);
  }
  if (distinct.size() < 2) return "the bracket needs at least two different exposures";
  return "";
}

namespace {

// Frame k's weight x radiance and weight over `roi`, per channel: bracketWeight times
// (t / t_longest)^2. The radiance a frame gives is its linear value over t, so its read noise is
// divided by t: t^2 is its inverse variance. Without it, a short exposure where a pixel is only
// noise (8-bit 10-30 from a noise of 0.4 % of full scale) would weigh as much as the long one
// that exposes it well. The shortest exposure keeps a tiny weight where it is clipped, so that
// a pixel no frame exposes keeps its lower bound.
void weightedRadiance(const cv::Mat& frame, const cv::Rect& roi, double exposure, double longest_exposure,
                      const ResponseCurve& response, bool shortest, bool longest, cv::Mat& weighted, cv::Mat& weight) {
  weighted.create(roi.size(), CV_32FC3);
  weight.create(roi.size(), CV_32FC3);
  const float inv_t = float(1.0 / exposure);
  const float precision = float(std::pow(exposure / longest_exposure, 2));
  constexpr float kFloor = 1e-6f;
  // Next to a clipped pixel a value is the edge of something brighter (and, once the frames are
  // moved onto one ball, may stand for the clipped pixel itself): only the shortest exposure
  // keeps it.
  cv::Mat clipped;
  if (!shortest) {
    cv::Mat channels[3];
    cv::split(frame(roi) == cv::Scalar::all(255), channels);
    clipped = channels[0] | channels[1] | channels[2];
    cv::dilate(clipped, clipped, cv::Mat());
  }
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec3b* in = frame.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    const unsigned char* near_clip = shortest ? nullptr : clipped.ptr<unsigned char>(y);
    cv::Vec3f* num = weighted.ptr<cv::Vec3f>(y);
    cv::Vec3f* den = weight.ptr<cv::Vec3f>(y);
    for (int x = 0; x < roi.width; ++x)
      for (int c = 0; c < 3; ++c) {
        const int z = in[x][c];
        float w = near_clip && near_clip[x] ? 0.0f : bracketWeight(z) * precision;
        if (shortest && z >= 128) w = std::max(w, kFloor);
        den[x][c] = w;
        num[x][c] = w * response.inverse[z][c] * inv_t;
      }
  }
}

std::pair<std::size_t, std::size_t> shortestAndLongest(const std::vector<double>& exposures) {
  const auto [lo, hi] = std::minmax_element(exposures.begin(), exposures.end());
  return {std::size_t(lo - exposures.begin()), std::size_t(hi - exposures.begin())};
}

cv::Mat divide(const cv::Mat& num, const cv::Mat& den) {
  cv::Mat out(num.size(), CV_32FC3);
  for (int y = 0; y < num.rows; ++y)
    for (int x = 0; x < num.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const float d = den.at<cv::Vec3f>(y, x)[c];
        out.at<cv::Vec3f>(y, x)[c] = d > 0 ? num.at<cv::Vec3f>(y, x)[c] / d : 0.0f;
      }
  return out;
}

// The ball's bounding square with a margin, inside the image.
cv::Rect squareAround(const Circle& b, int margin, const cv::Size& image) {
  const int side = int(std::ceil(2 * b.radius)) + 1 + 2 * margin;
  const cv::Rect square(int(std::floor(b.x - b.radius)) - margin, int(std::floor(b.y - b.radius)) - margin, side, side);
  return square & cv::Rect(0, 0, image.width, image.height);
}

}  // namespace

Circle meanBall(const std::vector<Circle>& balls) {
  Circle mean{0, 0, 0};
  for (const Circle& b : balls)
    mean.x += b.x / balls.size(), mean.y += b.y / balls.size(), mean.radius += b.radius / balls.size();
  return mean;
}

cv::Mat mergeBracketCrop(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures,
                         const std::vector<Circle>& balls, const ResponseCurve& response, int w) {
  const std::string why = checkBracket(frames, exposures);
  if (!why.empty()) throw std::invalid_argument("mergeBracketCrop: " + why);
  if (balls.size() != frames.size()) throw std::invalid_argument("mergeBracketCrop: one ball per frame expected");
  const auto [shortest, longest] = shortestAndLongest(exposures);
  // Merged per camera pixel (a crop pixel's footprint mixes pixels one frame clips and
  // another does not), in the geometry of the bracket's mean ball: each frame's weights and
  // weighted radiance are moved there (bilinear; exact for a ball that did not move).
  const Circle ref = meanBall(balls);
  const cv::Rect ref_roi = squareAround(ref, 2, frames[0].size());
  if (ref_roi.empty()) throw std::invalid_argument("mergeBracketCrop: the ball is outside the frames");
  cv::Mat num = cv::Mat::zeros(ref_roi.size(), CV_32FC3), den = cv::Mat::zeros(ref_roi.size(), CV_32FC3);
  cv::Mat weighted, weight, moved;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const Circle& b = balls[k];
    const cv::Rect roi = squareAround(b, 4, frames[k].size());
    if (roi.empty())
      throw std::invalid_argument("mergeBracketCrop: ball " + std::to_string(k) + " is outside its frame");
    weightedRadiance(frames[k], roi, exposures[k], exposures[longest], response, k == shortest, k == longest, weighted,
                     weight);
    // Reference-ROI pixel p -> frame-k-ROI pixel: b + (r_k / r_ref) (p + ref_roi.tl - ref) - roi.tl.
    const double s = b.radius / ref.radius;
    const cv::Matx23d to_frame(s, 0, b.x - roi.x + s * (ref_roi.x - ref.x), 0, s,
                               b.y - roi.y + s * (ref_roi.y - ref.y));
    cv::warpAffine(weighted, moved, to_frame, ref_roi.size(), cv::INTER_NEAREST | cv::WARP_INVERSE_MAP);
    num += moved;
    cv::warpAffine(weight, moved, to_frame, ref_roi.size(), cv::INTER_NEAREST | cv::WARP_INVERSE_MAP);
    den += moved;
  }
  return cropBall(divide(num, den), Circle{ref.x - ref_roi.x, ref.y - ref_roi.y, ref.radius}, w);
}

namespace {

// Radiance (grey: the mean of the channels' linear values over the exposure) of `frame` over
// `roi`, and where it is clear of clipping: no channel above 235, nor next to such a pixel.
void greyRadiance(const cv::Mat& frame, double exposure, const ResponseCurve& response, const cv::Rect& roi,
                  cv::Mat& radiance, cv::Mat& unclipped) {
  radiance.create(roi.size(), CV_32F);
  cv::Mat clipped(roi.size(), CV_8U);
  const float inv_t = float(1.0 / exposure) / 3;
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec3b* in = frame.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      const cv::Vec3b& z = in[x];
      radiance.at<float>(y, x) =
          (response.inverse[z[0]][0] + response.inverse[z[1]][1] + response.inverse[z[2]][2]) * inv_t;
      clipped.at<uchar>(y, x) = std::max({z[0], z[1], z[2]}) > 235 ? 255 : 0;
    }
  }
  cv::dilate(clipped, clipped, cv::Mat());
  unclipped = clipped == 0;
}

}  // namespace

cv::Point2d bracketShift(const cv::Mat& from, double from_exposure, const cv::Mat& to, double to_exposure,
                         const ResponseCurve& response, const cv::Rect& roi_in, int* shared) {
  if (shared) *shared = 0;
  // The longer exposure is the template: its gradients carry little noise where the shorter frame
  // reads the same radiance (a noisy gradient biases Lucas-Kanade towards no motion: the shorter
  // frame's gradients had found a third to nine tenths of a 1.6 px move).
  if (to_exposure > from_exposure) return -bracketShift(to, to_exposure, from, from_exposure, response, roi_in, shared);
  const cv::Rect roi = roi_in & cv::Rect(0, 0, std::min(from.cols, to.cols), std::min(from.rows, to.rows));
  if (roi.width < 8 || roi.height < 8) return {0, 0};
  cv::Mat tmpl, tmpl_ok, moving, moving_ok;
  greyRadiance(from, from_exposure, response, roi, tmpl, tmpl_ok);
  greyRadiance(to, to_exposure, response, roi, moving, moving_ok);
  // Template pixels that say something: unclipped, with unclipped neighbours for the gradient,
  // and bright enough that the shorter frame reads them (kReadable of full scale, about half a
  // webcam's read noise: the residual is linear, so its noise averages out, and where the
  // shorter frame reads nearly black the template's gradient, and so its weight, is small).
  // Chosen on the template alone: selecting on the noisy frame too (as in log radiance) biases.
  constexpr float kReadable = 0.002f;
  constexpr double kMaxShift = 3.0;        // px
  constexpr std::size_t kMinShared = 100;  // pixels
  const float min_radiance = float(kReadable / to_exposure);
  struct Sample {
    int x, y;
    float value, gx, gy;
  };
  std::vector<Sample> samples;
  for (int y = 1; y < roi.height - 1; ++y)
    for (int x = 1; x < roi.width - 1; ++x) {
      if (!tmpl_ok.at<uchar>(y, x) || !tmpl_ok.at<uchar>(y, x - 1) || !tmpl_ok.at<uchar>(y, x + 1) ||
          !tmpl_ok.at<uchar>(y - 1, x) || !tmpl_ok.at<uchar>(y + 1, x) || tmpl.at<float>(y, x) < min_radiance)
        continue;
      samples.push_back({x, y, tmpl.at<float>(y, x), 0.5f * (tmpl.at<float>(y, x + 1) - tmpl.at<float>(y, x - 1)),
                         0.5f * (tmpl.at<float>(y + 1, x) - tmpl.at<float>(y - 1, x))});
    }
  if (samples.size() < kMinShared) return {0, 0};
  double sxx = 0, sxy = 0, syy = 0;
  for (const Sample& s : samples) sxx += s.gx * s.gx, sxy += s.gx * s.gy, syy += s.gy * s.gy;
  const double det = sxx * syy - sxy * sxy;
  if (det <= 1e-6 * (sxx + syy) * (sxx + syy)) return {0, 0};  // no texture, or edges of one direction
  // to(p + d) = from(p); each step solves the template's normal equations (inverse compositional).
  cv::Point2d d(0, 0);
  std::size_t used = 0;
  for (int iteration = 0; iteration < 20; ++iteration) {
    double sxe = 0, sye = 0;
    used = 0;
    for (const Sample& s : samples) {
      const double u = s.x + d.x, v = s.y + d.y;
      const int x0 = int(std::floor(u)), y0 = int(std::floor(v));
      if (x0 < 0 || y0 < 0 || x0 + 1 >= roi.width || y0 + 1 >= roi.height) continue;
      if (!moving_ok.at<uchar>(y0, x0) || !moving_ok.at<uchar>(y0, x0 + 1) || !moving_ok.at<uchar>(y0 + 1, x0) ||
          !moving_ok.at<uchar>(y0 + 1, x0 + 1))
        continue;
      const double fx = u - x0, fy = v - y0;
      const double m = (1 - fy) * ((1 - fx) * moving.at<float>(y0, x0) + fx * moving.at<float>(y0, x0 + 1)) +
                       fy * ((1 - fx) * moving.at<float>(y0 + 1, x0) + fx * moving.at<float>(y0 + 1, x0 + 1));
      const double e = s.value - m;
      sxe += s.gx * e, sye += s.gy * e;
      ++used;
    }
    if (used < kMinShared) return {0, 0};
    const cv::Point2d step((syy * sxe - sxy * sye) / det, (sxx * sye - sxy * sxe) / det);
    d += step;
    // Without a pyramid, Lucas-Kanade converges within about the width of the template's edges;
    // a move beyond kMaxShift is a wrong solution (on a few hundred pixels it had run 8 px off).
    if (std::hypot(d.x, d.y) > kMaxShift) return {0, 0};
    if (std::hypot(step.x, step.y) < 0.005) break;
  }
  if (shared) *shared = int(used);
  return d;
}

cv::Mat mergeBracket(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures,
                     const ResponseCurve& response) {
  const std::string why = checkBracket(frames, exposures);
  if (!why.empty()) throw std::invalid_argument("mergeBracket: " + why);
  const auto [shortest, longest] = shortestAndLongest(exposures);
  const cv::Rect all(0, 0, frames[0].cols, frames[0].rows);
  cv::Mat num = cv::Mat::zeros(all.size(), CV_32FC3), den = cv::Mat::zeros(all.size(), CV_32FC3);
  cv::Mat weighted, weight;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    weightedRadiance(frames[k], all, exposures[k], exposures[longest], response, k == shortest, k == longest, weighted,
                     weight);
    num += weighted;
    den += weight;
  }
  return divide(num, den);
}

}  // namespace marvis_lighting

#include "marvis_sim/kinect_noise.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace marvis_sim {

double modelAxialSigma(double z) { return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4); }

double disparityStep(double z, const KinectNoiseParams& p) {
  return z * z * p.disparity_step_px / (p.ir_focal_px * p.baseline_m);
}

double quantiseDepth(double z, const KinectNoiseParams& p) {
  const double fb = p.ir_focal_px * p.baseline_m;
  const double disparity = std::round(fb / z / p.disparity_step_px) * p.disparity_step_px;
  return disparity > 0 ? fb / disparity : 0.0;
}

namespace {

// Standard deviation of the sensor's output around the true range z when Gaussian noise of
// sigma s is added before disparity quantisation and millimetre rounding, averaged over
// where z falls between two quantisation levels (a real surface spans many such phases).
double outputSigma(double z, double s, const KinectNoiseParams& p) {
  constexpr int kPhases = 16, kNoise = 41;
  const double q = disparityStep(z, p);
  double sum = 0, weight = 0;
  for (int i = 0; i < kPhases; ++i) {
    const double zt = z + q * ((i + 0.5) / kPhases - 0.5);
    for (int j = 0; j < kNoise; ++j) {
      const double n = -4.0 + 8.0 * j / (kNoise - 1);
      const double w = std::exp(-0.5 * n * n);
      const double out = std::round(quantiseDepth(zt + s * n, p) * 1000.0) / 1000.0;
      sum += w * (out - zt) * (out - zt);
      weight += w;
    }
  }
  return std::sqrt(sum / weight);
}

// Gaussian sigma that makes outputSigma equal the published sigma_z (bisection).
double calibrateSigma(double z, const KinectNoiseParams& p) {
  const double target = modelAxialSigma(z);
  if (outputSigma(z, 0.0, p) >= target) return 0.0;  // quantisation alone exceeds it
  double lo = 0.0, hi = target;
  for (int i = 0; i < 30; ++i) {
    const double mid = 0.5 * (lo + hi);
    (outputSigma(z, mid, p) < target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

double gaussianAxialSigma(double z, const KinectNoiseParams& p) {
  // Tabulated every centimetre from 0.3 m to 5 m on first use, linear in between.
  struct Table {
    KinectNoiseParams params;
    std::vector<double> sigma;
  };
  static thread_local Table table;
  constexpr double z0 = 0.3, dz = 0.01;
  constexpr int n = 471;
  if (table.sigma.empty() || table.params.baseline_m != p.baseline_m || table.params.ir_focal_px != p.ir_focal_px ||
      table.params.disparity_step_px != p.disparity_step_px) {
    table.params = p;
    table.sigma.resize(n);
    for (int i = 0; i < n; ++i) table.sigma[i] = calibrateSigma(z0 + i * dz, p);
  }
  const double x = std::clamp((z - z0) / dz, 0.0, n - 1.001);
  const int i = int(x);
  return table.sigma[i] + (x - i) * (table.sigma[i + 1] - table.sigma[i]);
}

namespace {

// White noise low-pass filtered at `scale_px`, rescaled to exactly unit variance.
cv::Mat unitLowPass(cv::Size size, double scale_px, std::mt19937_64& rng) {
  cv::Mat white(size, CV_32FC1);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) white.at<float>(y, x) = gauss(rng);
  cv::Mat smooth;
  cv::GaussianBlur(white, smooth, cv::Size(), scale_px, scale_px, cv::BORDER_REFLECT);
  cv::Scalar mean, stddev;
  cv::meanStdDev(smooth, mean, stddev);
  smooth = (smooth - mean[0]) / std::max(1e-12, stddev[0]);
  return smooth;
}

}  // namespace

cv::Mat fixedNoisePattern(cv::Size size, const KinectNoiseParams& p) {
  cv::Mat pattern(size, CV_32FC1, cv::Scalar(0));
  std::mt19937_64 rng(p.pattern_seed * 0x9E3779B97F4A7C15ULL + 12);
  if (p.fixed_pattern_share > 0)
    pattern += std::sqrt(p.fixed_pattern_share) * unitLowPass(size, p.pattern_scale_px, rng);
  if (p.banding_share > 0) {
    // Rows of the IR sensor read out with their own disparity offset: unit variance over rows.
    cv::Mat rows = unitLowPass(cv::Size(1, size.height), 0.7, rng);
    for (int y = 0; y < size.height; ++y) pattern.row(y) += std::sqrt(p.banding_share) * rows.at<float>(y, 0);
  }
  return pattern;
}

cv::Mat KinectNoiseModel::apply(const cv::Mat& clean, const cv::Mat& cos_incidence) {
  CV_Assert(clean.type() == CV_32FC1 && cos_incidence.type() == CV_32FC1 && clean.size() == cos_incidence.size());
  cv::Mat out(clean.size(), CV_16UC1, cv::Scalar(0));
  const bool fixed = params_.enabled && params_.hasFixedPattern();
  if (fixed && pattern_.size() != clean.size()) pattern_ = fixedNoisePattern(clean.size(), params_);
  // The frame's own share of the variance; the rest is the fixed pattern.
  const double temporal =
      fixed ? std::sqrt(std::max(0.0, 1.0 - params_.fixed_pattern_share - params_.banding_share)) : 1.0;
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double cos_max = std::cos(params_.max_incidence_deg * M_PI / 180.0);
  auto depthAt = [&](int x, int y) {
    x = std::clamp(x, 0, clean.cols - 1);
    y = std::clamp(y, 0, clean.rows - 1);
    const float z = clean.at<float>(y, x);
    return std::isfinite(z) ? z : 0.0f;
  };
  for (int y = 0; y < clean.rows; ++y)
    for (int x = 0; x < clean.cols; ++x) {
      int sx = x, sy = y;
      if (params_.enabled && params_.lateral_sigma_px > 0) {
        sx = x + int(std::lround(params_.lateral_sigma_px * gauss(rng_)));
        sy = y + int(std::lround(params_.lateral_sigma_px * gauss(rng_)));
      }
      const double z = depthAt(sx, sy);
      if (z <= 0) continue;
      if (!params_.enabled) {
        out.at<uint16_t>(y, x) = uint16_t(std::lround(z * 1000.0));
        continue;
      }
      if (z < params_.min_range_m || z > params_.max_range_m) continue;
      const int cx = std::clamp(sx, 0, clean.cols - 1), cy = std::clamp(sy, 0, clean.rows - 1);
      if (cos_incidence.at<float>(cy, cx) < cos_max) continue;
      // Silhouette: a neighbour much farther (or missing) means the pattern is occluded.
      bool edge = false;
      for (const auto& [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const double zn = depthAt(cx + dx, cy + dy);
        if (zn <= 0 || std::abs(zn - z) > params_.edge_jump_m) edge = true;
      }
      if (edge && uniform(rng_) < params_.edge_dropout) continue;
      double noisy;
      if (fixed)  // the pattern belongs to the sensor's pixel (x, y), not to where it looked
        noisy = z + gaussianAxialSigma(z, params_) * (temporal * gauss(rng_) + pattern_.at<float>(y, x));
      else
        noisy = z + gaussianAxialSigma(z, params_) * gauss(rng_);
      const double quantised = quantiseDepth(noisy, params_);
      const long mm = std::lround(quantised * 1000.0);
      if (mm > 0 && mm < 65535) out.at<uint16_t>(y, x) = uint16_t(mm);
    }
  return out;
}

double measureWallNoise(double z, const KinectNoiseParams& params, int frames, int width, int height,
                        std::uint64_t seed) {
  const cv::Mat facing(height, width, CV_32FC1, cv::Scalar(1.0f));
  KinectNoiseModel model(params, seed);
  double sum = 0, sum2 = 0;
  long n = 0;
  for (int f = 0; f < frames; ++f) {
    const double zf = z + disparityStep(z, params) * ((f + 0.5) / frames - 0.5);
    const cv::Mat mm = model.apply(cv::Mat(height, width, CV_32FC1, cv::Scalar(float(zf))), facing);
    for (int y = 1; y < mm.rows - 1; ++y)  // the border has fewer neighbours
      for (int x = 1; x < mm.cols - 1; ++x) {
        const uint16_t d = mm.at<uint16_t>(y, x);
        if (!d) continue;
        const double e = d / 1000.0 - zf;
        sum += e;
        sum2 += e * e;
        ++n;
      }
  }
  if (n == 0) return 0.0;
  const double mean = sum / n;
  return std::sqrt(std::max(0.0, sum2 / n - mean * mean));
}

}  // namespace marvis_sim

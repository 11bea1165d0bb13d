#include "marvis_sim/kinect_noise.hpp"

#include <algorithm>
#include <cmath>

namespace marvis_sim {

double modelAxialSigma(double z) { return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4); }

double disparityStep(double z, const KinectNoiseParams& p) {
  return z * z * p.disparity_step_px / (p.ir_focal_px * p.baseline_m);
}

double gaussianAxialSigma(double z, const KinectNoiseParams& p) {
  const double q = disparityStep(z, p), mm = 0.001;
  const double var = modelAxialSigma(z) * modelAxialSigma(z) - q * q / 12.0 - mm * mm / 12.0;
  return var > 0 ? std::sqrt(var) : 0.0;
}

double quantiseDepth(double z, const KinectNoiseParams& p) {
  const double fb = p.ir_focal_px * p.baseline_m;
  const double disparity = std::round(fb / z / p.disparity_step_px) * p.disparity_step_px;
  return disparity > 0 ? fb / disparity : 0.0;
}

cv::Mat KinectNoiseModel::apply(const cv::Mat& clean, const cv::Mat& cos_incidence) {
  CV_Assert(clean.type() == CV_32FC1 && cos_incidence.type() == CV_32FC1 &&
            clean.size() == cos_incidence.size());
  cv::Mat out(clean.size(), CV_16UC1, cv::Scalar(0));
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
      const double noisy = z + gaussianAxialSigma(z, params_) * gauss(rng_);
      const double quantised = quantiseDepth(noisy, params_);
      const long mm = std::lround(quantised * 1000.0);
      if (mm > 0 && mm < 65535) out.at<uint16_t>(y, x) = uint16_t(mm);
    }
  return out;
}

}  // namespace marvis_sim

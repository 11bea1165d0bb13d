// Depth-sensor model of a Kinect v1 (structured light), after Nguyen, Izadi & Lovell,
// "Modeling Kinect Sensor Noise for Improved 3D Reconstruction and Tracking" (3DIMPVT 2012):
//  - axial noise sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2 m (z in m, surfaces facing the sensor);
//  - lateral noise of about 0.8 px: each pixel reports the depth seen a random sub-pixel
//    offset away, which makes silhouettes ragged;
//  - disparity quantisation (1/8 px steps of a 7.5 cm baseline, 580 px IR focal length) and
//    16-bit millimetre output;
//  - no depth at depth discontinuities (silhouettes), at grazing angles and out of range.
// The Gaussian part is calibrated numerically so that, after disparity quantisation and
// millimetre rounding, the output's standard deviation equals the published sigma_z
// (averaged over where the true range falls between two quantisation levels).
// Realistic recordings split that Gaussian into a part drawn anew every frame and a part
// fixed for the sensor (the same every frame for a pattern seed): a spatially correlated
// error and a per-row offset (banding), added before disparity quantisation like the rest,
// which averaging frames does not remove. The shares are of the variance (the fixed map is
// scaled by the calibrated sigma at each pixel's range), so the per-pixel sigma stays Nguyen's.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <random>
#include <utility>

namespace marvis_sim {

struct KinectNoiseParams {
  bool enabled = true;
  double lateral_sigma_px = 0.8;
  double baseline_m = 0.075;
  double ir_focal_px = 580.0;
  double disparity_step_px = 1.0 / 8.0;
  double min_range_m = 0.4;
  double max_range_m = 4.0;
  double max_incidence_deg = 78.0;  // no return beyond this angle to the surface normal
  double edge_jump_m = 0.03;        // a neighbour this much farther marks a silhouette
  double edge_dropout = 0.7;        // probability of losing a silhouette pixel
  double fixed_pattern_share = 0;   // of the variance: low-pass pattern, fixed per pattern_seed
  double banding_share = 0;         // of the variance: one offset per row, fixed per pattern_seed
  double pattern_scale_px = 6.0;    // correlation length of the fixed pattern
  std::uint64_t pattern_seed = 1;
  bool hasFixedPattern() const { return fixed_pattern_share > 0 || banding_share > 0; }
};

// The published axial standard deviation (metres) at range z (metres).
double modelAxialSigma(double z_m);
// Depth step (metres) of one disparity quantum at range z.
double disparityStep(double z_m, const KinectNoiseParams& p);
// Gaussian sigma applied before quantisation, so that the total matches modelAxialSigma.
double gaussianAxialSigma(double z_m, const KinectNoiseParams& p);
// Range after disparity quantisation (metres).
double quantiseDepth(double z_m, const KinectNoiseParams& p);

// The fixed part of the noise in units of the calibrated Gaussian sigma (CV_32FC1): a
// unit-variance low-pass pattern times sqrt(fixed_pattern_share) plus unit-variance row
// offsets times sqrt(banding_share). Deterministic for params.pattern_seed; zero without shares.
cv::Mat fixedNoisePattern(cv::Size size, const KinectNoiseParams& params);

class KinectNoiseModel {
 public:
  // fixed_pattern: fixedNoisePattern of the image size (made on first use when empty).
  explicit KinectNoiseModel(const KinectNoiseParams& params = {}, std::uint64_t seed = 1,
                            cv::Mat fixed_pattern = cv::Mat())
      : params_(params), rng_(seed), pattern_(std::move(fixed_pattern)) {}

  // clean_depth: CV_32FC1 metres (0 or NaN = no surface); cos_incidence: CV_32FC1, cosine
  // between the view ray and the surface normal. Returns CV_16UC1 millimetres, 0 = invalid.
  cv::Mat apply(const cv::Mat& clean_depth, const cv::Mat& cos_incidence);

  const KinectNoiseParams& params() const { return params_; }

 private:
  KinectNoiseParams params_;
  std::mt19937_64 rng_;
  cv::Mat pattern_;
};

// Measured standard deviation (metres) of the model's output on a fronto-parallel wall at
// range z, over `frames` frames of width x height pixels; the wall steps through one
// disparity quantum over the frames, as a real surface spans every quantisation phase.
double measureWallNoise(double z, const KinectNoiseParams& params, int frames = 8, int width = 640, int height = 480,
                        std::uint64_t seed = 2012);

}  // namespace marvis_sim

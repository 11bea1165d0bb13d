#include "marvis_sim/kinect_noise.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace marvis_sim;

TEST(KinectNoise, ModelIsNguyen2012) {
  EXPECT_NEAR(modelAxialSigma(0.4), 0.0012, 1e-12);
  EXPECT_NEAR(modelAxialSigma(0.7), 0.0012 + 0.0019 * 0.09, 1e-12);
  EXPECT_NEAR(modelAxialSigma(1.4), 0.0031, 1e-12);
}

TEST(KinectNoise, MeasuredAxialSigmaMatchesTheModel) {
  KinectNoiseParams p;
  for (double z : {0.6, 0.7, 1.0, 1.3, 2.5}) {
    const double sigma = measureWallNoise(z, p, 8, 320, 240, 42);
    EXPECT_NEAR(sigma / modelAxialSigma(z), 1.0, 0.04) << "z = " << z << " sigma = " << sigma;
  }
}

TEST(KinectNoise, DisparityIsQuantised) {
  KinectNoiseParams p;
  // Depths from a quantised disparity: consecutive steps are z^2 / (f b) / 8 apart.
  const double z = 1.0, q = disparityStep(z, p);
  EXPECT_NEAR(q, 1.0 / (580 * 0.075) / 8, 1e-12);
  EXPECT_NEAR(quantiseDepth(z, p), quantiseDepth(z + 0.3 * q, p), 0.2 * q);
  EXPECT_NEAR(quantiseDepth(quantiseDepth(z, p), p), quantiseDepth(z, p), 1e-12);
  // Far away the steps grow with z^2: quantisation takes a larger share of the noise.
  EXPECT_LT(gaussianAxialSigma(3.0, p) / modelAxialSigma(3.0), gaussianAxialSigma(0.7, p) / modelAxialSigma(0.7));
  EXPECT_GT(gaussianAxialSigma(0.7, p), 0.0);
}

TEST(KinectNoise, DropsGrazingSilhouetteAndOutOfRangePixels) {
  KinectNoiseParams p;
  p.lateral_sigma_px = 0;  // keep pixels in place for this test
  cv::Mat depth(40, 40, CV_32FC1, cv::Scalar(0.8f));
  cv::Mat cosine(40, 40, CV_32FC1, cv::Scalar(1.0f));
  depth(cv::Rect(0, 0, 10, 40)).setTo(0.2f);                               // too near
  depth(cv::Rect(30, 0, 10, 40)).setTo(std::nanf(""));                     // no surface
  cosine(cv::Rect(10, 0, 5, 40)).setTo(float(std::cos(85 * M_PI / 180)));  // grazing
  KinectNoiseModel model(p, 3);
  const cv::Mat mm = model.apply(depth, cosine);
  EXPECT_EQ(cv::countNonZero(mm(cv::Rect(0, 0, 15, 40))), 0);
  EXPECT_EQ(cv::countNonZero(mm(cv::Rect(30, 0, 10, 40))), 0);
  // Interior pixels all valid, near 800 mm; the silhouette column next to the hole loses most.
  const cv::Mat inner = mm(cv::Rect(17, 2, 10, 36));
  EXPECT_EQ(cv::countNonZero(inner), inner.total());
  double lo, hi;
  cv::minMaxLoc(inner, &lo, &hi);
  EXPECT_GT(lo, 790);
  EXPECT_LT(hi, 810);
  EXPECT_LT(cv::countNonZero(mm(cv::Rect(29, 0, 1, 40))), 25);
}

TEST(KinectNoise, DisabledIsExactMillimetres) {
  KinectNoiseParams p;
  p.enabled = false;
  cv::Mat depth(4, 4, CV_32FC1, cv::Scalar(0.7234f));
  KinectNoiseModel model(p);
  const cv::Mat mm = model.apply(depth, cv::Mat(4, 4, CV_32FC1, cv::Scalar(1.0f)));
  EXPECT_EQ(mm.at<uint16_t>(2, 2), 723);
}

TEST(KinectNoise, DeterministicPerSeed) {
  KinectNoiseParams p;
  cv::Mat depth(30, 30, CV_32FC1, cv::Scalar(0.9f)), cosine(30, 30, CV_32FC1, cv::Scalar(1.0f));
  KinectNoiseModel a(p, 7), b(p, 7), c(p, 8);
  const cv::Mat da = a.apply(depth, cosine), db = b.apply(depth, cosine), dc = c.apply(depth, cosine);
  EXPECT_EQ(cv::norm(da, db, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(da, dc, cv::NORM_INF), 0.0);
}

namespace {
// Realistic mode: 35 % of the variance a fixed low-pass pattern, 10 % row banding.
KinectNoiseParams withFixedPattern(std::uint64_t pattern_seed = 1) {
  KinectNoiseParams p;
  p.fixed_pattern_share = 0.35;
  p.banding_share = 0.10;
  p.pattern_seed = pattern_seed;
  return p;
}

// Per-pixel temporal mean of the error (metres) of `frames` frames of a wall at z that steps
// through one disparity quantum, as measureWallNoise does.
cv::Mat temporalMeanError(double z, const KinectNoiseParams& p, int frames, cv::Size size) {
  const cv::Mat facing(size, CV_32FC1, cv::Scalar(1.0f));
  KinectNoiseModel model(p, 99);
  cv::Mat sum(size, CV_64FC1, cv::Scalar(0)), count(size, CV_64FC1, cv::Scalar(0));
  for (int f = 0; f < frames; ++f) {
    const double zf = z + disparityStep(z, p) * ((f + 0.5) / frames - 0.5);
    const cv::Mat mm = model.apply(cv::Mat(size, CV_32FC1, cv::Scalar(float(zf))), facing);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        if (const uint16_t d = mm.at<uint16_t>(y, x)) {
          sum.at<double>(y, x) += d / 1000.0 - zf;
          count.at<double>(y, x) += 1;
        }
  }
  return sum / cv::max(count, 1.0);
}

double stddev(const cv::Mat& m) {
  cv::Scalar mean, sd;
  cv::meanStdDev(m, mean, sd);
  return sd[0];
}
}  // namespace

TEST(KinectNoise, FixedPatternKeepsTheCalibratedSigma) {
  for (double z : {0.5, 0.7, 1.0, 1.3}) {
    const double sigma = measureWallNoise(z, withFixedPattern(), 8, 320, 240, 42);
    EXPECT_NEAR(sigma / modelAxialSigma(z), 1.0, 0.04) << "z = " << z << " sigma = " << sigma;
  }
}

TEST(KinectNoise, FixedPatternIsTheSameEveryFrameForASeed) {
  const cv::Size size(160, 120);
  const KinectNoiseParams p = withFixedPattern(5);
  EXPECT_EQ(cv::norm(fixedNoisePattern(size, p), fixedNoisePattern(size, p), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(fixedNoisePattern(size, p), fixedNoisePattern(size, withFixedPattern(6)), cv::NORM_INF), 0.5);
  // Its variance is the fixed shares of the calibrated sigma's.
  EXPECT_NEAR(stddev(fixedNoisePattern(size, p)), std::sqrt(0.45), 0.05);
  EXPECT_EQ(cv::countNonZero(fixedNoisePattern(size, KinectNoiseParams{})), 0);
  // Two frames with different temporal seeds share the fixed part: their errors correlate
  // (by about the fixed share of the variance); without it they do not.
  auto correlation = [&](const KinectNoiseParams& params) {
    cv::Mat depth(size, CV_32FC1, cv::Scalar(0.8f)), facing(size, CV_32FC1, cv::Scalar(1.0f));
    KinectNoiseModel a(params, 7), b(params, 8);
    cv::Mat ea, eb;
    a.apply(depth, facing).convertTo(ea, CV_64FC1);
    b.apply(depth, facing).convertTo(eb, CV_64FC1);
    ea -= cv::mean(ea)[0];
    eb -= cv::mean(eb)[0];
    return ea.dot(eb) / std::sqrt(ea.dot(ea) * eb.dot(eb));
  };
  KinectNoiseParams fixed = withFixedPattern(5);
  fixed.lateral_sigma_px = 0;
  KinectNoiseParams clean;
  clean.lateral_sigma_px = 0;
  EXPECT_GT(correlation(fixed), 0.3);
  EXPECT_LT(std::abs(correlation(clean)), 0.1);
}

TEST(KinectNoise, AveragingFramesLeavesTheFixedPatternAndRowBanding) {
  const cv::Size size(320, 240);
  const double z = 0.7, sigma = modelAxialSigma(z);
  const int frames = 32;
  const cv::Mat real = temporalMeanError(z, withFixedPattern(), frames, size);
  const cv::Mat clean = temporalMeanError(z, KinectNoiseParams{}, frames, size);
  // Independent noise averages away (sigma / sqrt(32) = 0.18 sigma); the fixed part stays.
  EXPECT_LT(stddev(clean), 0.3 * sigma);
  EXPECT_GT(stddev(real), 0.5 * sigma);
  // Rows: each has its own offset in the averaged image.
  cv::Mat row_real, row_clean;
  cv::reduce(real, row_real, 1, cv::REDUCE_AVG);
  cv::reduce(clean, row_clean, 1, cv::REDUCE_AVG);
  EXPECT_LT(stddev(row_clean), 0.05 * sigma);
  EXPECT_GT(stddev(row_real), 0.2 * sigma);
  // The figures, in units of sigma, in the test's XML report.
  RecordProperty("mean_sd_clean", std::to_string(stddev(clean) / sigma));
  RecordProperty("mean_sd_real", std::to_string(stddev(real) / sigma));
  RecordProperty("row_sd_clean", std::to_string(stddev(row_clean) / sigma));
  RecordProperty("row_sd_real", std::to_string(stddev(row_real) / sigma));
}

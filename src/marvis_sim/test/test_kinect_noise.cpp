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
  depth(cv::Rect(0, 0, 10, 40)).setTo(0.2f);                // too near
  depth(cv::Rect(30, 0, 10, 40)).setTo(std::nanf(""));      // no surface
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

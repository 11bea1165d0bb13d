// Rectification of a distorted camera: a point seen through a Kinect v1 lens lands, after
// rectify, where the ideal pinhole camera of P projects it, also at the image corners where
// the distortion moves it most; depth on one surface is interpolated onto each rectified ray,
// across a step it takes the nearest raw pixel, and no depth is made up.
#include "marvis_tracking/rectification.hpp"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

using marvis_tracking::CameraCalibration;
using marvis_tracking::Rectifier;

namespace {

// The Kinect v1 RGB lens of the realistic recordings (Burrus's calibration), 640x480.
CameraCalibration kinectLens() {
  CameraCalibration c;
  c.width = 640, c.height = 480;
  c.K = {525, 0, 319.5, 0, 525, 239.5, 0, 0, 1};
  c.D = {0.2645, -0.8399, -0.0020, 0.0014, 0.9119};
  c.P = {525, 0, 319.5, 0, 0, 525, 239.5, 0, 0, 0, 1, 0};
  return c;
}

// Where the real (distorted) camera sees the ray of the ideal camera's pixel (u, v).
cv::Point2d rawPixelOf(const CameraCalibration& c, double u, double v) {
  const cv::Matx33d K(c.K.data());
  std::vector<cv::Point3d> ray{{(u - c.P[2]) / c.P[0], (v - c.P[6]) / c.P[5], 1.0}};
  std::vector<cv::Point2d> raw;
  cv::projectPoints(ray, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, c.D, raw);
  return raw[0];
}

// Centroid of the bright pixels within `radius` of `near`.
cv::Point2d centroid(const cv::Mat& grey, cv::Point2d near, int radius) {
  double sx = 0, sy = 0, sw = 0;
  for (int y = int(near.y) - radius; y <= int(near.y) + radius; ++y)
    for (int x = int(near.x) - radius; x <= int(near.x) + radius; ++x) {
      if (x < 0 || y < 0 || x >= grey.cols || y >= grey.rows) continue;
      const double w = grey.at<uchar>(y, x);
      sx += w * x, sy += w * y, sw += w;
    }
  return sw > 0 ? cv::Point2d(sx / sw, sy / sw) : cv::Point2d(-1, -1);
}

}  // namespace

TEST(Rectification, PointsLandWherePinholeProjectsThemIncludingCorners) {
  const CameraCalibration c = kinectLens();
  // Spots the real lens images: each at the raw pixel of an ideal pixel near a corner, an
  // edge or the centre.
  const std::vector<cv::Point2d> ideal = {{30, 30}, {610, 30}, {30, 450}, {610, 450}, {320, 240}, {320, 25}, {25, 240}};
  cv::Mat raw(c.height, c.width, CV_8UC3, cv::Scalar::all(0));
  for (const auto& p : ideal) {
    const cv::Point2d r = rawPixelOf(c, p.x, p.y);
    ASSERT_TRUE(r.x > 3 && r.y > 3 && r.x < c.width - 4 && r.y < c.height - 4) << r;
    // Sub-pixel spot: a Gaussian of sigma 1.2 px at the raw position.
    for (int y = int(r.y) - 5; y <= int(r.y) + 5; ++y)
      for (int x = int(r.x) - 5; x <= int(r.x) + 5; ++x) {
        const double d2 = (x - r.x) * (x - r.x) + (y - r.y) * (y - r.y);
        raw.at<cv::Vec3b>(y, x) = cv::Vec3b::all(uchar(255 * std::exp(-d2 / (2 * 1.44))));
      }
  }
  // The corners move by pixels: ignoring the lens would show.
  EXPECT_GT(cv::norm(rawPixelOf(c, 30, 30) - cv::Point2d(30, 30)), 5.0);

  const auto rectifier = Rectifier::create(c);
  ASSERT_TRUE(rectifier.ok()) << rectifier.error();
  EXPECT_FALSE(rectifier.value().identity());
  const cv::Mat rect = rectifier.value().rectifyColour(raw);
  ASSERT_EQ(rect.size(), raw.size());
  cv::Mat grey;
  cv::cvtColor(rect, grey, cv::COLOR_RGB2GRAY);
  for (const auto& p : ideal) {
    const cv::Point2d found = centroid(grey, p, 6);
    EXPECT_NEAR(found.x, p.x, 0.3) << "spot of ideal pixel " << p;
    EXPECT_NEAR(found.y, p.y, 0.3) << "spot of ideal pixel " << p;
  }
}

TEST(Rectification, DepthAcrossAStepTakesTheNearestRawPixelAndInventsNone) {
  const CameraCalibration c = kinectLens();
  // Raw depth that encodes its own column and row: 16UC1 = 1000 + column, and a float map
  // with a hole (NaN) and a wall step.
  cv::Mat raw_mm(c.height, c.width, CV_16UC1);
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) raw_mm.at<uint16_t>(y, x) = uint16_t(1000 + x);
  const auto rectifier = Rectifier::create(c);
  ASSERT_TRUE(rectifier.ok());
  const cv::Mat rect_mm = rectifier.value().rectifyDepth(raw_mm);
  ASSERT_EQ(rect_mm.type(), CV_16UC1);
  for (const cv::Point2d p : {cv::Point2d(5, 5), cv::Point2d(634, 474), cv::Point2d(320, 240), cv::Point2d(600, 40)}) {
    const cv::Point2d r = rawPixelOf(c, p.x, p.y);
    const int v = rect_mm.at<uint16_t>(int(p.y), int(p.x));
    if (r.x < -0.5 || r.x > c.width - 0.5) {
      EXPECT_EQ(v, 0) << "outside the raw image there is no depth, at " << p;
    } else {
      EXPECT_NEAR(v, 1000 + std::lround(r.x), 1) << "at " << p;
    }
  }
  // Only values of the raw image appear: a step from 0.6 m to 1.5 m stays a step.
  cv::Mat step(c.height, c.width, CV_32FC1, cv::Scalar(0.6f));
  step.colRange(300, c.width).setTo(1.5f);
  step.at<float>(100, 100) = std::nanf("");
  const cv::Mat rect_m = rectifier.value().rectifyDepth(step);
  int invented = 0, outside_nan = 0;
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      const float d = rect_m.at<float>(y, x);
      if (std::isnan(d))
        ++outside_nan;
      else if (d != 0.6f && d != 1.5f)
        ++invented;
    }
  EXPECT_EQ(invented, 0);
  EXPECT_GT(outside_nan, 0);  // the hole, and float depth outside the raw image is NaN (REP 118)
}

// A slanted plane seen through the lens: each rectified pixel's depth is the plane's along that
// pixel's own ray (the nearest raw pixel's would be up to half a pixel off: 0.3 mm here).
TEST(Rectification, DepthOfASmoothSurfaceLiesOnTheRectifiedRay) {
  const CameraCalibration c = kinectLens();
  const cv::Matx33d K(c.K.data());
  // z = 0.75 + 0.5 x: the plane's depth along the ray (x, y, 1).
  auto planeDepth = [](double x, double y) { return 0.75 / (1.0 - 0.5 * x) + 0 * y; };
  cv::Mat raw(c.height, c.width, CV_32FC1);
  std::vector<cv::Point2d> pixels, rays;
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u) pixels.emplace_back(u, v);
  cv::undistortPoints(pixels, rays, K, c.D);
  for (std::size_t i = 0; i < pixels.size(); ++i)
    raw.at<float>(int(pixels[i].y), int(pixels[i].x)) = float(planeDepth(rays[i].x, rays[i].y));
  const auto rectifier = Rectifier::create(c);
  ASSERT_TRUE(rectifier.ok());
  const cv::Mat rect = rectifier.value().rectifyDepth(raw);
  double worst = 0;
  int compared = 0;
  for (int v = 20; v < c.height - 20; v += 7)
    for (int u = 20; u < c.width - 20; u += 7) {
      const float d = rect.at<float>(v, u);
      ASSERT_TRUE(std::isfinite(d)) << "no depth at " << u << "," << v;
      const double truth = planeDepth((u - c.P[2]) / c.P[0], (v - c.P[6]) / c.P[5]);
      worst = std::max(worst, std::abs(d - truth));
      ++compared;
    }
  EXPECT_GT(compared, 4000);
  EXPECT_LT(worst * 1000, 0.02) << "mm off the plane";
}

TEST(Rectification, UndistortedCameraPassesImagesUnchanged) {
  CameraCalibration c = kinectLens();
  c.D = {0, 0, 0, 0, 0};
  const auto rectifier = Rectifier::create(c);
  ASSERT_TRUE(rectifier.ok());
  EXPECT_TRUE(rectifier.value().identity());
  cv::Mat depth(c.height, c.width, CV_16UC1, cv::Scalar(700));
  EXPECT_EQ(rectifier.value().rectifyDepth(depth).data, depth.data);  // no copy
  // P empty (some drivers): the rectified camera is K.
  c.P = {};
  EXPECT_FLOAT_EQ(marvis_tracking::rectifiedIntrinsics(c).fx, 525.f);
  EXPECT_TRUE(marvis_tracking::isRectified(c));
}

TEST(Rectification, BadCalibrationsAndImagesAreRefusedWithAReason) {
  CameraCalibration c = kinectLens();
  c.D = {0.1, 0.2, 0.3};
  auto r = Rectifier::create(c);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("3 coefficients"), std::string::npos) << r.error();
  c = kinectLens();
  c.K[0] = 0;
  EXPECT_FALSE(Rectifier::create(c).ok());
  c = kinectLens();
  c.D[1] = std::nan("");
  EXPECT_FALSE(Rectifier::create(c).ok());
  c = kinectLens();
  c.width = 0;
  EXPECT_FALSE(Rectifier::create(c).ok());
  c = kinectLens();  // a camera_info claiming a huge size: refused before its maps are allocated
  c.width = c.height = 1 << 20;
  r = Rectifier::create(c);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("larger than"), std::string::npos) << r.error();
  const auto good = Rectifier::create(kinectLens());
  ASSERT_TRUE(good.ok());
  EXPECT_THROW(good.value().rectifyDepth(cv::Mat(240, 320, CV_16UC1, cv::Scalar(0))), std::invalid_argument);
  EXPECT_THROW(good.value().rectifyDepth(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0))), std::invalid_argument);
}

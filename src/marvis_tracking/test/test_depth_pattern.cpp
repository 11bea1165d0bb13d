// The depth sensor's fixed pattern (depth_pattern.hpp): calibrated from synthetic walls with
// a known per-pixel error, it recovers that error; removed from a view, it leaves the
// readings on their plane; a wall through a lens shows no pattern; bad files and views are
// refused with a reason.
#include "marvis_tracking/depth_pattern.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>

using namespace marvis_tracking;

namespace {

constexpr int kW = 160, kH = 120;

CameraCalibration camera(std::vector<double> D = {}) {
  CameraCalibration c;
  c.width = kW, c.height = kH;
  c.K = {130, 0, 80, 0, 130, 60, 0, 0, 1};
  c.D = std::move(D);
  return c;
}

// The true error at a pixel: a zero-mean wave pattern growing linearly with range.
double trueError(int x, int y, double z) {
  return 0.001 * std::sin(2 * M_PI * x / 37.0) * std::cos(2 * M_PI * y / 23.0) * (0.5 + z);
}

// The ray (z = 1) that raw pixel (u, v) sees: plumb_bob k1, k2, p1, p2 inverted by fixed-point
// iteration (independent of OpenCV's undistortPoints, which the calibrator uses).
Eigen::Vector3d rayOf(const CameraCalibration& c, double u, double v) {
  const double xd = (u - c.K[2]) / c.K[0], yd = (v - c.K[5]) / c.K[4];
  double x = xd, y = yd;
  if (!c.D.empty())
    for (int i = 0; i < 50; ++i) {
      const double r2 = x * x + y * y, radial = 1 + c.D[0] * r2 + c.D[1] * r2 * r2;
      const double dx = 2 * c.D[2] * x * y + c.D[3] * (r2 + 2 * x * x);
      const double dy = c.D[2] * (r2 + 2 * y * y) + 2 * c.D[3] * x * y;
      x = (xd - dx) / radial, y = (yd - dy) / radial;
    }
  return {x, y, 1.0};
}

// One view of a wall at `distance` tilted by (ax, ay), with the pattern (if asked) and
// temporal noise of `noise_m`, in metres (CV_32FC1) or millimetres (CV_16UC1).
cv::Mat wall(const CameraCalibration& c, double distance, double ax, double ay, bool pattern, double noise_m,
             std::mt19937& rng, bool millimetres = false) {
  const Eigen::Vector3d n =
      Eigen::AngleAxisd(ax, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(ay, Eigen::Vector3d::UnitY()) *
      Eigen::Vector3d(0, 0, -1);
  const double offset = n.dot(Eigen::Vector3d(0, 0, distance));
  std::normal_distribution<double> gauss(0, noise_m);
  cv::Mat out(c.height, c.width, millimetres ? CV_16UC1 : CV_32FC1);
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      const double z = offset / n.dot(rayOf(c, x, y));
      const double d = z + (pattern ? trueError(x, y, z) : 0.0) + gauss(rng);
      if (millimetres)
        out.at<uint16_t>(y, x) = uint16_t(std::lround(d * 1000));
      else
        out.at<float>(y, x) = float(d);
    }
  return out;
}

DepthPattern calibrated(const CameraCalibration& c, bool pattern, int views = 80) {
  auto made = DepthPatternCalibrator::create(c);
  EXPECT_TRUE(made.ok()) << made.error();
  DepthPatternCalibrator cal = made.value();
  std::mt19937 rng(3);
  for (int i = 0; i < views; ++i) {
    const double phase = 2 * M_PI * i / views;
    const auto fit = cal.add(wall(c, 0.8 - 0.3 * std::cos(phase), 0.2 * std::sin(3 * phase),
                                  0.2 * std::sin(2 * phase + 0.5), pattern, 0.0002, rng));
    EXPECT_TRUE(fit.ok()) << fit.error();
  }
  auto p = cal.finish(20);
  EXPECT_TRUE(p.ok()) << p.error();
  return p.value();
}

// RMS over the image of the pattern's error minus the truth at range z (metres).
double patternErrorRms(const DepthPattern& p, double z, bool truth) {
  double sum2 = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const double d = p.errorAt(x, y, float(z)) - (truth ? trueError(x, y, z) : 0.0);
      sum2 += d * d;
    }
  return std::sqrt(sum2 / (kW * kH));
}

// RMS of a view's readings about the true plane along each ray (metres).
double rmsAboutWall(const CameraCalibration& c, const cv::Mat& depth_m, double distance) {
  double sum2 = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const double e = depth_m.at<float>(y, x) - distance;  // a wall facing the camera: z is its distance
      sum2 += e * e;
    }
  (void)c;
  return std::sqrt(sum2 / (kW * kH));
}

}  // namespace

TEST(DepthPattern, CalibrationRecoversAKnownPatternAtEveryRange) {
  const DepthPattern p = calibrated(camera(), true);
  EXPECT_EQ(p.walls, 80);
  EXPECT_LT(p.z_min_m, 0.55);  // the tilted walls' near and far corners
  EXPECT_GT(p.z_max_m, 1.1);
  for (double z : {0.55, 0.8, 1.05}) {
    const double truth = std::sqrt(0.25) * 0.001 * (0.5 + z);  // RMS of the wave: amplitude / 2
    EXPECT_LT(patternErrorRms(p, z, true), 0.1 * truth) << "at " << z << " m (pattern " << truth * 1000 << " mm RMS)";
  }
}

TEST(DepthPattern, RemovingItLeavesOnlyTheNoiseOfTheFrame) {
  const CameraCalibration c = camera();
  const DepthPattern p = calibrated(c, true);
  std::mt19937 rng(11);
  for (double distance : {0.6, 0.9}) {
    const cv::Mat raw = wall(c, distance, 0, 0, true, 0.0, rng);
    const cv::Mat fixed = removeDepthPattern(p, raw);
    EXPECT_GT(rmsAboutWall(c, raw, distance), 0.0005);
    EXPECT_LT(rmsAboutWall(c, fixed, distance), 0.0001) << "at " << distance << " m";
  }
  // Millimetres in, millimetres out; no reading stays none.
  cv::Mat mm = wall(c, 0.7, 0, 0, true, 0.0, rng, true);
  mm.at<uint16_t>(5, 5) = 0;
  const cv::Mat fixed = removeDepthPattern(p, mm);
  ASSERT_EQ(fixed.type(), CV_16UC1);
  EXPECT_EQ(fixed.at<uint16_t>(5, 5), 0);
  cv::Mat metres;
  fixed.convertTo(metres, CV_32FC1, 0.001);
  metres.at<float>(5, 5) = 0.7f;
  EXPECT_LT(rmsAboutWall(c, metres, 0.7), 0.00045);  // the millimetre rounding alone: 0.29 mm
  cv::Mat with_nan = wall(c, 0.7, 0, 0, true, 0.0, rng);
  with_nan.at<float>(3, 4) = NAN;
  EXPECT_TRUE(std::isnan(removeDepthPattern(p, with_nan).at<float>(3, 4)));
  EXPECT_THROW(removeDepthPattern(p, cv::Mat(kH, kW + 1, CV_32FC1, cv::Scalar(1))), std::invalid_argument);
  EXPECT_THROW(removeDepthPattern(p, cv::Mat(kH, kW, CV_8UC1, cv::Scalar(1))), std::invalid_argument);
  EXPECT_EQ(removeDepthPattern(DepthPattern{}, with_nan).data, with_nan.data);  // none: the image itself
}

TEST(DepthPattern, AWallSeenThroughALensShowsNoPattern) {
  // Readings placed on the wrong rays would bend the wall: a spurious pattern of millimetres.
  const DepthPattern p = calibrated(camera({0.26, -0.84, -0.002, 0.0014}), false);
  EXPECT_LT(patternErrorRms(p, 0.8, false), 0.00005);
}

TEST(DepthPattern, SavedAndLoadedItIsTheSame) {
  const DepthPattern p = calibrated(camera(), true, 40);
  const std::string path = ::testing::TempDir() + "/pattern.depthpattern";
  ASSERT_TRUE(saveDepthPattern(p, path).ok());
  const auto loaded = loadDepthPattern(path);
  ASSERT_TRUE(loaded.ok()) << loaded.error();
  EXPECT_EQ(loaded.value().width, kW);
  EXPECT_EQ(loaded.value().walls, 40);
  EXPECT_EQ(loaded.value().z_min_m, p.z_min_m);
  EXPECT_EQ(cv::norm(loaded.value().offset_m, p.offset_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(loaded.value().slope, p.slope, cv::NORM_INF), 0.0);
}

TEST(DepthPattern, ABadFileIsRefusedWithAReason) {
  const std::string dir = ::testing::TempDir();
  EXPECT_NE(loadDepthPattern(dir + "/no_such.depthpattern").error().find("cannot open"), std::string::npos);
  std::ofstream(dir + "/text.depthpattern") << "not a pattern at all, but long enough for a header";
  EXPECT_NE(loadDepthPattern(dir + "/text.depthpattern").error().find("not a depth pattern"), std::string::npos);
  // A header that claims a huge image is refused before anything is allocated.
  const DepthPattern p = calibrated(camera(), true, 25);
  const std::string good = dir + "/good.depthpattern";
  ASSERT_TRUE(saveDepthPattern(p, good).ok());
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::string huge = bytes;
  const std::int32_t big = 1 << 20;
  huge.replace(12, 4, reinterpret_cast<const char*>(&big), 4);
  huge.replace(16, 4, reinterpret_cast<const char*>(&big), 4);
  std::ofstream(dir + "/huge.depthpattern", std::ios::binary) << huge;
  EXPECT_NE(loadDepthPattern(dir + "/huge.depthpattern").error().find("claims a size"), std::string::npos);
  std::ofstream(dir + "/short.depthpattern", std::ios::binary) << bytes.substr(0, bytes.size() - 7);
  EXPECT_NE(loadDepthPattern(dir + "/short.depthpattern").error().find("bytes"), std::string::npos);
  std::string wild = bytes;
  const float far = 5.0f;  // an offset of 5 m is no sensor's
  wild.replace(32 + 4 * 100, 4, reinterpret_cast<const char*>(&far), 4);
  std::ofstream(dir + "/wild.depthpattern", std::ios::binary) << wild;
  EXPECT_NE(loadDepthPattern(dir + "/wild.depthpattern").error().find("out of range"), std::string::npos);
  EXPECT_FALSE(saveDepthPattern(DepthPattern{}, dir + "/empty.depthpattern").ok());
}

TEST(DepthPattern, WhatIsNotAWallIsRefused) {
  DepthPatternCalibrator cal = DepthPatternCalibrator::create(camera()).value();
  std::mt19937 rng(5);
  EXPECT_FALSE(cal.add(cv::Mat(kH, kW + 2, CV_32FC1, cv::Scalar(1))).ok());
  EXPECT_FALSE(cal.add(cv::Mat(kH, kW, CV_8UC1, cv::Scalar(1))).ok());
  cv::Mat sparse(kH, kW, CV_32FC1, cv::Scalar(0));
  sparse(cv::Rect(0, 0, 40, 40)).setTo(0.8);
  EXPECT_NE(cal.add(sparse).error().find("fill"), std::string::npos);
  // Two walls half and half, 20 cm apart: no plane holds most readings.
  cv::Mat step = wall(camera(), 0.7, 0, 0, false, 0.001, rng);
  step(cv::Rect(0, 0, kW / 2, kH)) += 0.2;
  const auto stepped = cal.add(step);
  EXPECT_NE(stepped.error().find("not a flat wall"), std::string::npos) << stepped.error();
  EXPECT_EQ(cal.walls(), 0);
  EXPECT_FALSE(cal.finish().ok());
  // A bad camera is refused too.
  CameraCalibration no_focal = camera();
  no_focal.K[0] = 0;
  EXPECT_FALSE(DepthPatternCalibrator::create(no_focal).ok());
}

TEST(DepthPattern, AnObjectBeforeTheWallIsLeftOut) {
  const CameraCalibration c = camera();
  DepthPatternCalibrator cal = DepthPatternCalibrator::create(c).value();
  std::mt19937 rng(9);
  for (int i = 0; i < 30; ++i) {
    cv::Mat view = wall(c, 0.6 + 0.02 * i, 0.05, -0.05, false, 0.001, rng);
    view(cv::Rect(20, 20, 30, 30)) -= 0.15;  // a box 15 cm before the wall
    const auto fit = cal.add(view);
    ASSERT_TRUE(fit.ok()) << fit.error();
    EXPECT_LT(fit.value().points, kW * kH - 850);
    EXPECT_NEAR(fit.value().rms_mm, 1.0, 0.2);
  }
  const DepthPattern p = cal.finish(20).value();
  EXPECT_EQ(p.errorAt(30, 30, 0.8f), 0.0f);  // never on the wall: no correction
  EXPECT_LT(patternErrorRms(p, 0.8, false), 0.0003);
}

#include <gtest/gtest.h>

#include <cmath>

#include "marvis_tracking/camera_intrinsics.hpp"

using marvis_tracking::intrinsicsFromFov;
using marvis_tracking::nominalKinectIntrinsics;

TEST(IntrinsicsFromFov, FocalLengthFromTheFieldOfView) {
  // The field of view of a 525 px focal length at 640x480.
  const double hfov = 2.0 * std::atan(320.0 / 525.0);
  const double vfov = 2.0 * std::atan(240.0 / 525.0);
  auto k = intrinsicsFromFov(640, 480, hfov, vfov);
  ASSERT_TRUE(k.ok()) << k.error();
  EXPECT_NEAR(k.value().fx, 525.0, 1e-9);
  EXPECT_NEAR(k.value().fy, 525.0, 1e-9);
  EXPECT_DOUBLE_EQ(k.value().cx, 320.0);
  EXPECT_DOUBLE_EQ(k.value().cy, 240.0);
  EXPECT_EQ(k.value().width, 640);
  EXPECT_EQ(k.value().height, 480);
}

TEST(IntrinsicsFromFov, Ps1080ColourFieldOfView) {
  // The field of view a PS1080 reports for its colour camera (radians).
  auto k = intrinsicsFromFov(640, 480, 1.0225999, 0.79661566);
  ASSERT_TRUE(k.ok());
  EXPECT_NEAR(k.value().fx, 640 / (2 * std::tan(1.0225999 / 2)), 1e-9);
  EXPECT_NEAR(k.value().fx, 570.8, 0.5);
}

TEST(IntrinsicsFromFov, MatricesAreRowMajor) {
  auto k = intrinsicsFromFov(320, 240, 1.0, 0.8).value();
  const auto K = marvis_tracking::cameraMatrix(k);
  EXPECT_DOUBLE_EQ(K[0], k.fx);
  EXPECT_DOUBLE_EQ(K[2], k.cx);
  EXPECT_DOUBLE_EQ(K[4], k.fy);
  EXPECT_DOUBLE_EQ(K[5], k.cy);
  EXPECT_DOUBLE_EQ(K[8], 1.0);
  const auto P = marvis_tracking::projectionMatrix(k);
  EXPECT_DOUBLE_EQ(P[2], k.cx);
  EXPECT_DOUBLE_EQ(P[3], 0.0);
  EXPECT_DOUBLE_EQ(P[6], k.cy);
  EXPECT_DOUBLE_EQ(P[10], 1.0);
}

TEST(IntrinsicsFromFov, RejectsUnusableInput) {
  EXPECT_FALSE(intrinsicsFromFov(640, 480, 0.0, 0.8).ok());
  EXPECT_FALSE(intrinsicsFromFov(640, 480, 1.0, 3.2).ok());
  EXPECT_FALSE(intrinsicsFromFov(640, 480, NAN, 0.8).ok());
  auto bad_size = intrinsicsFromFov(0, 480, 1.0, 0.8);
  ASSERT_FALSE(bad_size.ok());
  EXPECT_NE(bad_size.error().find("0x480"), std::string::npos) << bad_size.error();
}

TEST(NominalKinectIntrinsics, ScalesTheSpecDefaults) {
  auto vga = nominalKinectIntrinsics(640, 480);
  EXPECT_DOUBLE_EQ(vga.fx, 525.0);
  EXPECT_DOUBLE_EQ(vga.fy, 525.0);
  EXPECT_DOUBLE_EQ(vga.cx, 320.0);
  EXPECT_DOUBLE_EQ(vga.cy, 240.0);
  auto qvga = nominalKinectIntrinsics(320, 240);
  EXPECT_DOUBLE_EQ(qvga.fx, 262.5);
  EXPECT_DOUBLE_EQ(qvga.cx, 160.0);
}

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "marvis_tracking/frame_conversion.hpp"

using marvis_tracking::depthBufferToMat;
using marvis_tracking::rgbBufferToMat;

TEST(DepthBufferToMat, KeepsMillimetresAndZeroAsInvalid) {
  const std::vector<std::uint16_t> mm = {0, 500, 1300, 65535, 1, 0};
  auto depth = depthBufferToMat(mm.data(), mm.size() * 2, 3, 2);
  ASSERT_TRUE(depth.ok()) << depth.error();
  const cv::Mat& image = depth.value();
  EXPECT_EQ(image.type(), CV_16UC1);
  EXPECT_EQ(image.cols, 3);
  EXPECT_EQ(image.rows, 2);
  EXPECT_EQ(image.at<std::uint16_t>(0, 0), 0);
  EXPECT_EQ(image.at<std::uint16_t>(0, 2), 1300);
  EXPECT_EQ(image.at<std::uint16_t>(1, 0), 65535);
  EXPECT_EQ(image.at<std::uint16_t>(1, 2), 0);
}

TEST(DepthBufferToMat, CopiesSoTheDriverMayReuseItsBuffer) {
  std::vector<std::uint16_t> mm = {1000, 2000};
  auto depth = depthBufferToMat(mm.data(), mm.size() * 2, 2, 1);
  ASSERT_TRUE(depth.ok());
  mm[0] = 7;
  EXPECT_EQ(depth.value().at<std::uint16_t>(0, 0), 1000);
}

TEST(DepthBufferToMat, HonoursTheRowStride) {
  // Two rows of 2 pixels, each row padded to 3 pixels (6 bytes).
  const std::vector<std::uint16_t> mm = {11, 12, 999, 21, 22, 999};
  auto depth = depthBufferToMat(mm.data(), mm.size() * 2, 2, 2, 6);
  ASSERT_TRUE(depth.ok()) << depth.error();
  EXPECT_EQ(depth.value().at<std::uint16_t>(1, 0), 21);
  EXPECT_EQ(depth.value().at<std::uint16_t>(1, 1), 22);
  EXPECT_TRUE(depth.value().isContinuous());
}

TEST(DepthBufferToMat, RejectsBuffersThatDoNotFit) {
  const std::vector<std::uint16_t> mm(4, 0);
  auto small = depthBufferToMat(mm.data(), mm.size() * 2, 640, 480);
  ASSERT_FALSE(small.ok());
  EXPECT_NE(small.error().find("640x480 needs 614400"), std::string::npos) << small.error();
  EXPECT_FALSE(depthBufferToMat(nullptr, 0, 2, 2).ok());
  EXPECT_FALSE(depthBufferToMat(mm.data(), 8, 2, 2, 2).ok());  // stride below a row
  EXPECT_FALSE(depthBufferToMat(mm.data(), 8, 0, 2).ok());
}

TEST(RgbBufferToMat, KeepsRgbOrder) {
  const std::vector<std::uint8_t> rgb = {255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30};
  auto colour = rgbBufferToMat(rgb.data(), rgb.size(), 2, 2);
  ASSERT_TRUE(colour.ok()) << colour.error();
  EXPECT_EQ(colour.value().type(), CV_8UC3);
  EXPECT_EQ(colour.value().at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(colour.value().at<cv::Vec3b>(1, 0), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(colour.value().at<cv::Vec3b>(1, 1), cv::Vec3b(10, 20, 30));
}

TEST(RgbBufferToMat, RejectsAShortBuffer) {
  const std::vector<std::uint8_t> rgb(11, 0);
  EXPECT_FALSE(rgbBufferToMat(rgb.data(), rgb.size(), 2, 2).ok());
}

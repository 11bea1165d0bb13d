// The depth conversions at the topic boundary (marvis_msgs/depth_image.h, REP 118): a float
// depth image leaves with NaN where there is none, and every spelling of "none" reads as 0.
#include <marvis_msgs/depth_image.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>
#include <limits>

namespace {

sensor_msgs::Image floatImage(const std::vector<float>& values, int width, int height, int padding = 0) {
  sensor_msgs::Image m;
  m.width = width, m.height = height, m.encoding = "32FC1";
  m.step = width * 4 + padding;
  m.data.assign(static_cast<std::size_t>(m.step) * height, 0xAB);  // padding bytes are garbage
  for (int v = 0; v < height; ++v) std::memcpy(&m.data[v * m.step], &values[v * width], width * 4);
  return m;
}

TEST(DepthImage, NoDepthLeavesAsNaN) {
  cv::Mat metres =
      (cv::Mat_<float>(2, 3) << 0.5f, 0.f, -1.f, std::numeric_limits<float>::infinity(), 1.25f, std::nanf(""));
  std_msgs::Header header;
  header.frame_id = "camera_rgb_optical_frame";
  const sensor_msgs::ImagePtr msg = marvis_msgs::depthToMsg(header, metres);
  ASSERT_EQ(msg->encoding, "32FC1");
  EXPECT_EQ(msg->header.frame_id, "camera_rgb_optical_frame");
  ASSERT_EQ(msg->width, 3u);
  ASSERT_EQ(msg->height, 2u);
  ASSERT_EQ(msg->step, 12u);
  const float* d = reinterpret_cast<const float*>(msg->data.data());
  EXPECT_FLOAT_EQ(d[0], 0.5f);
  EXPECT_FLOAT_EQ(d[4], 1.25f);
  for (int i : {1, 2, 3, 5}) EXPECT_TRUE(std::isnan(d[i])) << i;
}

TEST(DepthImage, EverySpellingOfNoneReadsAsZero) {
  const float inf = std::numeric_limits<float>::infinity();
  const cv::Mat m = marvis_msgs::depthFromMsg(floatImage({0.75f, std::nanf(""), -inf, inf, 0.f, -0.2f}, 3, 2, 8));
  ASSERT_EQ(m.type(), CV_32FC1);
  ASSERT_EQ(m.size(), cv::Size(3, 2));
  EXPECT_FLOAT_EQ(m.at<float>(0, 0), 0.75f);
  for (int i = 1; i < 6; ++i) EXPECT_EQ(m.at<float>(i / 3, i % 3), 0.f) << i;
}

TEST(DepthImage, MillimetresBecomeMetres) {
  sensor_msgs::Image m;
  m.width = 2, m.height = 1, m.encoding = "16UC1", m.step = 4;
  const uint16_t mm[2] = {750, 0};
  m.data.resize(4);
  std::memcpy(m.data.data(), mm, 4);
  const cv::Mat metres = marvis_msgs::depthFromMsg(m);
  EXPECT_FLOAT_EQ(metres.at<float>(0, 0), 0.75f);
  EXPECT_EQ(metres.at<float>(0, 1), 0.f);
}

TEST(DepthImage, RoundTripKeepsDepthAndNone) {
  cv::Mat metres(48, 64, CV_32FC1, cv::Scalar(0));
  cv::circle(metres, {32, 24}, 10, cv::Scalar(0.8), -1);
  const cv::Mat back = marvis_msgs::depthFromMsg(*marvis_msgs::depthToMsg(std_msgs::Header(), metres));
  EXPECT_EQ(cv::norm(back, metres, cv::NORM_INF), 0.0);
}

TEST(DepthImage, BadImagesAreRefusedWithTheReason) {
  sensor_msgs::Image rgb = floatImage({1.f}, 1, 1);
  rgb.encoding = "rgb8";
  EXPECT_THROW(marvis_msgs::depthFromMsg(rgb), std::invalid_argument);
  sensor_msgs::Image short_data = floatImage({1.f, 2.f}, 2, 1);
  short_data.height = 2;  // claims two rows, holds one
  try {
    marvis_msgs::depthFromMsg(short_data);
    FAIL() << "a truncated image was read";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fewer than step x height"), std::string::npos) << e.what();
  }
  // A header that claims a huge image is refused before anything is allocated for it.
  sensor_msgs::Image huge = floatImage({1.f}, 1, 1);
  huge.width = huge.height = 1u << 20;
  huge.step = huge.width * 4;
  try {
    marvis_msgs::depthFromMsg(huge);
    FAIL() << "a huge image was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("larger than"), std::string::npos) << e.what();
  }
  sensor_msgs::Image empty = floatImage({}, 0, 0);
  EXPECT_THROW(marvis_msgs::depthFromMsg(empty), std::invalid_argument);
  sensor_msgs::Image short_step = floatImage({1.f, 2.f}, 2, 1);
  short_step.step = 4;
  EXPECT_THROW(marvis_msgs::depthFromMsg(short_step), std::invalid_argument);
  EXPECT_THROW(marvis_msgs::depthToMsg(std_msgs::Header(), cv::Mat(2, 2, CV_16UC1)), std::invalid_argument);
}

}  // namespace

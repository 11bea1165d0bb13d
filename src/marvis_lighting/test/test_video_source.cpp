// The probe camera's frame source on a video file written here: frames in RGB order at their
// size, the end of the file, rewinding; and a clear error for what cannot be opened.
#include "marvis_lighting/video_source.hpp"

#include <gtest/gtest.h>
#include <opencv2/videoio.hpp>

#include <cstdio>

using namespace marvis_lighting;

namespace {

std::string writeVideo(int frames) {
  const std::string path = ::testing::TempDir() + "marvis_video_source.avi";
  cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30, cv::Size(160, 120));
  EXPECT_TRUE(w.isOpened());
  for (int i = 0; i < frames; ++i) w.write(cv::Mat(120, 160, CV_8UC3, cv::Scalar(200, 40, 10)));  // BGR: blue
  return path;
}

}  // namespace

TEST(VideoSource, ReadsAFileInRgbOrderUntilItsEndAndRewinds) {
  const std::string path = writeVideo(5);
  VideoSourceConfig c;
  c.device = path;
  VideoSource source(c);
  EXPECT_TRUE(source.isFile());
  cv::Mat rgb;
  int n = 0;
  while (source.read(rgb)) {
    ASSERT_EQ(rgb.type(), CV_8UC3);
    ASSERT_EQ(rgb.size(), cv::Size(160, 120));
    const cv::Vec3b px = rgb.at<cv::Vec3b>(60, 80);
    EXPECT_GT(px[2], 150);  // blue last in RGB
    EXPECT_LT(px[0], 60);
    ++n;
  }
  EXPECT_EQ(n, 5);
  EXPECT_TRUE(source.rewind());
  EXPECT_TRUE(source.read(rgb));
  std::remove(path.c_str());
}

TEST(VideoSource, WhatCannotBeOpenedIsNamed) {
  VideoSourceConfig c;
  c.device = "/dev/marvis-no-such-camera";
  try {
    VideoSource s(c);
    FAIL() << "opened a missing camera";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/marvis-no-such-camera"), std::string::npos) << e.what();
  }
  const std::string text = ::testing::TempDir() + "marvis_not_a_video.avi";
  std::FILE* f = std::fopen(text.c_str(), "w");
  std::fputs("not a video", f);
  std::fclose(f);
  c.device = text;
  EXPECT_THROW(VideoSource s(c), std::runtime_error);
  std::remove(text.c_str());
  c.device = "";
  EXPECT_THROW(VideoSource s(c), std::runtime_error);
}

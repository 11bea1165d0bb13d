#include "marvis_tracking/face_detector.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#ifndef MARVIS_SHARED_DATA
#define MARVIS_SHARED_DATA "../shared/data"
#endif

using marvis_tracking::FaceDetector;
using marvis_tracking::FaceDetectorParams;

TEST(FaceDetector, FindsTheFaceInARealPhoto) {
  cv::Mat photo = cv::imread(std::string(MARVIS_SHARED_DATA) + "/faces/astronaut.png");
  ASSERT_FALSE(photo.empty());
  FaceDetector detector;
  auto face = detector.detect(photo, true);
  ASSERT_TRUE(face.has_value());
  // The astronaut's face lies in the upper middle of the photo.
  const cv::Point c = (face->tl() + face->br()) / 2;
  EXPECT_GT(c.x, 150);
  EXPECT_LT(c.x, 300);
  EXPECT_LT(c.y, 250);
  EXPECT_GT(face->width, 60);
  // The second call searches near the last face and finds the same one.
  auto again = detector.detect(photo, true);
  ASSERT_TRUE(again.has_value());
  EXPECT_LT((*again & *face).area(), face->area() + 1);
  EXPECT_GT((*again & *face).area(), face->area() / 2);
}

TEST(FaceDetector, FindsNothingInAFlatImage) {
  FaceDetector detector;
  cv::Mat flat(480, 640, CV_8UC3, cv::Scalar(90, 120, 150));
  EXPECT_FALSE(detector.detect(flat).has_value());
  EXPECT_FALSE(detector.detect(cv::Mat()).has_value());
}

TEST(FaceDetector, RejectsBadInputClearly) {
  FaceDetectorParams bad;
  bad.cascade_path = "/nonexistent/cascade.xml";
  EXPECT_THROW({ FaceDetector d(bad); }, std::runtime_error);
  FaceDetector detector;
  cv::Mat four(100, 100, CV_8UC4, cv::Scalar::all(0));
  EXPECT_THROW(detector.detect(four), std::invalid_argument);
  cv::Mat floats(100, 100, CV_32FC1, cv::Scalar::all(0));
  EXPECT_THROW(detector.detect(floats), std::invalid_argument);
}

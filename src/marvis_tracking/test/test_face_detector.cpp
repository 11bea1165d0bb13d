#include "marvis_tracking/face_detector.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <utility>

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

namespace {

// The astronaut photo, 320 px wide, on a white 640x480 canvas, lit from one side: its grey
// scaled by a ramp from 10 % (left) to 100 % (right) raised to `ramp_power`, then mapped to
// [0, top]. Like the recordings under ennis (one strong window) or pisa (a bright sky).
cv::Mat sideLitPhoto(double ramp_power, double top) {
  cv::Mat photo = cv::imread(std::string(MARVIS_SHARED_DATA) + "/faces/astronaut.png", cv::IMREAD_GRAYSCALE);
  if (photo.empty()) return photo;
  cv::resize(photo, photo, cv::Size(320, 320), 0, 0, cv::INTER_AREA);
  cv::Mat lit(photo.size(), CV_8UC1);
  for (int v = 0; v < photo.rows; ++v)
    for (int u = 0; u < photo.cols; ++u) {
      const double light = std::pow(0.1 + 0.9 * u / (photo.cols - 1.0), ramp_power);
      lit.at<uchar>(v, u) = cv::saturate_cast<uchar>(photo.at<uchar>(v, u) / 255.0 * light * top);
    }
  cv::Mat canvas(480, 640, CV_8UC1, cv::Scalar(255));
  lit.copyTo(canvas(cv::Rect(160, 80, 320, 320)));
  return canvas;
}

// The face of the photo on that canvas: about x 215-330, y 100-180 (the photo's face box
// at 512 px is near (170..270, 40..150)).
void expectOnTheFace(const std::optional<cv::Rect>& face) {
  ASSERT_TRUE(face.has_value());
  const cv::Point c = (face->tl() + face->br()) / 2;
  EXPECT_GT(c.x, 240);
  EXPECT_LT(c.x, 340);
  EXPECT_GT(c.y, 100);
  EXPECT_LT(c.y, 200);
  EXPECT_GT(face->width, 40);
  EXPECT_LT(face->width, 140);
}

}  // namespace

TEST(FaceDetector, FindsAFaceLitFromOneSideAndDarkened) {
  for (const auto& [power, top] : {std::pair<double, double>{1.0, 120.0}, {2.0, 255.0}}) {
    SCOPED_TRACE("ramp power " + std::to_string(power) + ", brightest grey " + std::to_string(top));
    const cv::Mat image = sideLitPhoto(power, top);
    ASSERT_FALSE(image.empty());
    // The seed's detector alone (Haar on the equalised image) misses it ...
    FaceDetectorParams seed;
    seed.fallbacks.clear();
    FaceDetector seed_only(seed);
    EXPECT_FALSE(seed_only.detect(image).has_value());
    // ... the default's fallback stage (alt2 on the locally normalised image) finds it.
    FaceDetector detector;
    const auto face = detector.detect(image);
    expectOnTheFace(face);
    EXPECT_EQ(detector.lastStage(), 1);
    // Frame after frame, near the last face, with the stage that found it.
    expectOnTheFace(detector.detect(image));
  }
}

TEST(FaceDetector, SearchesOnlyTheGivenRegion) {
  cv::Mat photo = cv::imread(std::string(MARVIS_SHARED_DATA) + "/faces/astronaut.png");
  ASSERT_FALSE(photo.empty());
  FaceDetector detector;
  EXPECT_FALSE(detector.detect(photo, true, cv::Rect(300, 300, 200, 200)).has_value());  // no face there
  EXPECT_TRUE(detector.detect(photo, true, cv::Rect(100, 0, 300, 300)).has_value());
}

TEST(FaceDetector, RejectsABadFallbackCascade) {
  FaceDetectorParams bad;
  bad.fallbacks = {{"/nonexistent/fallback.xml", marvis_tracking::Contrast::LocalNormalize}};
  EXPECT_THROW({ FaceDetector d(bad); }, std::runtime_error);
  bad.fallbacks.clear();
  bad.normalize_sigma = 0;
  EXPECT_THROW({ FaceDetector d(bad); }, std::invalid_argument);
}

// While the head is tracked, a face found in the frame before is searched at about its size
// only (size_range_followed).
// It is found again at its size; after a sudden zoom by 1.45 (a gap in the stream) its box
// grows towards the new size within a few frames instead of being lost.
TEST(FaceDetector, FollowsAFaceAtItsSizeAndCatchesUpWithAZoom) {
  const cv::Mat photo = cv::imread(std::string(MARVIS_SHARED_DATA) + "/faces/astronaut.png");
  ASSERT_FALSE(photo.empty());
  FaceDetector detector;
  ASSERT_LT(detector.params().size_range_followed, detector.params().size_range);
  const auto first = detector.detect(photo, true);
  ASSERT_TRUE(first.has_value());
  const auto again = detector.detect(photo, true, cv::Rect(), true);
  ASSERT_TRUE(again.has_value());
  EXPECT_NEAR(again->width, first->width, 0.1 * first->width);
  const cv::Point2f centre(first->x + first->width / 2.f, first->y + first->height / 2.f);
  cv::Mat zoomed;
  cv::warpAffine(photo, zoomed, cv::getRotationMatrix2D(centre, 0, 1.45), photo.size());
  int widest = 0;
  for (int frame = 0; frame < 5; ++frame)
    if (const auto f = detector.detect(zoomed, true, cv::Rect(), true)) widest = std::max(widest, f->width);
  EXPECT_GT(widest, 1.2 * first->width);
  FaceDetectorParams bad;
  bad.size_range_followed = 0.5;
  EXPECT_THROW({ FaceDetector d(bad); }, std::invalid_argument);
}

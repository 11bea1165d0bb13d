// The head seeded without a face: the nearest head-sized depth blob (in front of a wider
// torso and a wall), and a point given by the user.
#include "marvis_tracking/face_segmentation.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>

using namespace marvis_tracking;

namespace {

constexpr float kFx = 525.f, kCx = 320.f, kCy = 240.f;

struct Scene {
  cv::Mat depth_m;  // CV_32FC1
  cv::Mat head;     // CV_8UC1: the head's pixels
  cv::Mat torso;
};

// A wall at 1.2 m, a torso 45 cm wide at 0.85 m from 10 cm below the head down, and an
// ellipsoidal head 16 cm wide and 22 cm tall whose front is at 0.66 m.
Scene headTorsoWall(bool with_head = true, float head_width = 0.16f) {
  Scene s;
  s.depth_m = cv::Mat(480, 640, CV_32FC1, cv::Scalar(1.2f));
  s.head = cv::Mat(480, 640, CV_8UC1, cv::Scalar(0));
  s.torso = cv::Mat(480, 640, CV_8UC1, cv::Scalar(0));
  const float z_head = 0.70f, a = 0.5f * head_width, b = 0.11f;
  const float torso_top = 0.11f + 0.10f;  // metres below the head's centre
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const float x = (u - kCx) / kFx, y = (v - kCy) / kFx;  // rays at unit depth
      if (std::abs(x * 0.85f) < 0.225f && y * 0.85f > torso_top) {
        s.depth_m.at<float>(v, u) = 0.85f;
        s.torso.at<uchar>(v, u) = 255;
      }
      const float ex = x * z_head / a, ey = y * z_head / b;
      if (with_head && ex * ex + ey * ey < 1) {
        s.depth_m.at<float>(v, u) = z_head - 0.04f + 0.06f * (ex * ex + ey * ey);
        s.head.at<uchar>(v, u) = 255;
        s.torso.at<uchar>(v, u) = 0;
      }
    }
  return s;
}

cv::Mat flatColour() { return cv::Mat(480, 640, CV_8UC3, cv::Scalar(120, 110, 100)); }

int countKept(const cv::Mat& depth_m, const cv::Mat& mask) {
  cv::Mat kept = (depth_m > 0) & mask;
  return cv::countNonZero(kept);
}

}  // namespace

TEST(HeadBlob, FindsTheHeadInFrontOfATorsoAndAWall) {
  const Scene s = headTorsoWall();
  const auto head = findHeadBlob(s.depth_m, kFx);
  ASSERT_TRUE(head.has_value());
  const cv::Rect truth = cv::boundingRect(s.head);
  EXPECT_EQ((head->roi & truth).area(), truth.area()) << "the head box holds the whole head";
  EXPECT_LT(head->roi.area(), 2 * truth.area()) << "and not much more";
  EXPECT_NEAR(head->z, 0.68f, 0.03f);
}

TEST(HeadBlob, FindsNothingWithoutAHeadSizedBlob) {
  EXPECT_FALSE(findHeadBlob(headTorsoWall(false).depth_m, kFx).has_value());        // torso and wall
  EXPECT_FALSE(findHeadBlob(headTorsoWall(true, 0.40f).depth_m, kFx).has_value());  // too wide
  EXPECT_FALSE(findHeadBlob(cv::Mat(480, 640, CV_32FC1, cv::Scalar(0)), kFx).has_value());
}

TEST(HeadBlob, RejectsBadInput) {
  EXPECT_THROW(findHeadBlob(cv::Mat(480, 640, CV_16UC1, cv::Scalar(700)), kFx), std::invalid_argument);
  EXPECT_THROW(findHeadBlob(headTorsoWall().depth_m, 0.f), std::invalid_argument);
  HeadBlobParams bad;
  bad.max_width = 0.05f;
  EXPECT_THROW(findHeadBlob(headTorsoWall().depth_m, kFx, bad), std::invalid_argument);
}

TEST(FaceSegmenter, SeedsTheHeadFromTheDepthBlobAfterFramesWithoutAFace) {
  const Scene s = headTorsoWall();
  FaceSegmentationParams p;
  p.blob_after_frames = 3;
  FaceSegmenter segmenter(p);
  for (int frame = 1; frame <= 4; ++frame) {
    const SegmentedDepth out = segmenter.process(flatColour(), s.depth_m, true);
    EXPECT_FALSE(out.face_detected);
    if (frame < 3) {
      EXPECT_EQ(out.head_source, HeadSource::None) << "frame " << frame;
      EXPECT_EQ(cv::countNonZero(out.raw_m), 0) << "frame " << frame;
      continue;
    }
    EXPECT_EQ(out.head_source, HeadSource::DepthBlob) << "frame " << frame;
    const int head = cv::countNonZero(s.head);
    EXPECT_GT(countKept(out.raw_m, s.head), 0.95 * head) << "the head is kept";
    EXPECT_LT(countKept(out.raw_m, s.torso), 0.1 * head) << "the torso is not";
    EXPECT_EQ(countKept(out.raw_m, ~(s.head | s.torso)), 0) << "nor the wall";
  }
  // Without restricting (tracking), nothing is cut but the background.
  EXPECT_EQ(segmenter.process(flatColour(), s.depth_m, false).head_source, HeadSource::None);
}

TEST(FaceSegmenter, NeverUsesTheBlobWhenDisabled) {
  FaceSegmentationParams p;
  p.blob_after_frames = -1;
  FaceSegmenter segmenter(p);
  for (int frame = 0; frame < 5; ++frame)
    EXPECT_EQ(segmenter.process(flatColour(), headTorsoWall().depth_m, true).head_source, HeadSource::None);
}

TEST(FaceSegmenter, AUserPointSeedsTheHeadAtOnce) {
  const Scene s = headTorsoWall();
  FaceSegmentationParams p;
  p.blob_after_frames = -1;  // only the point can seed it
  FaceSegmenter segmenter(p);
  segmenter.setUserPoint(cv::Point2f(322.f, 236.f));  // on the face
  const SegmentedDepth out = segmenter.process(flatColour(), s.depth_m, true);
  EXPECT_EQ(out.head_source, HeadSource::UserPoint);
  const int head = cv::countNonZero(s.head);
  EXPECT_GT(countKept(out.raw_m, s.head), 0.95 * head);
  EXPECT_LT(countKept(out.raw_m, s.torso), 0.1 * head);
  EXPECT_EQ(countKept(out.raw_m, ~(s.head | s.torso)), 0);
  EXPECT_TRUE(segmenter.hasUserPoint());

  // With no depth near the point any more, the point is dropped.
  cv::Mat empty(480, 640, CV_32FC1, cv::Scalar(0));
  EXPECT_EQ(segmenter.process(flatColour(), empty, true).head_source, HeadSource::None);
  EXPECT_FALSE(segmenter.hasUserPoint());
  EXPECT_THROW(segmenter.setUserPoint(cv::Point2f(NAN, 3.f)), std::invalid_argument);
  EXPECT_THROW(segmenter.setFocalLength(-1.f), std::invalid_argument);
}

TEST(HeadBlob, RegionAtAPointStaysNearIt) {
  const Scene s = headTorsoWall();
  const auto at_head = headRegionAt(s.depth_m, cv::Point(320, 240), kFx);
  ASSERT_TRUE(at_head.has_value());
  EXPECT_NEAR(at_head->z, 0.68f, 0.03f);
  EXPECT_TRUE(at_head->roi.contains(cv::Point(320, 240)));
  const auto at_torso = headRegionAt(s.depth_m, cv::Point(320, 430), kFx);
  ASSERT_TRUE(at_torso.has_value());
  EXPECT_NEAR(at_torso->z, 0.85f, 0.01f);
  EXPECT_FALSE(headRegionAt(cv::Mat(480, 640, CV_32FC1, cv::Scalar(0)), cv::Point(320, 240), kFx).has_value());
}

// A patient's neck and shoulders do not turn with the head: the head box of a face ends
// just above the face box's bottom (the chin), so that neither is fused into the head's model.
TEST(FaceSegmenter, HeadBoxOfAFaceLeavesOutNeckAndShoulders) {
  const Scene s = headTorsoWall();
  const cv::Rect head = cv::boundingRect(s.head);
  // A Viola-Jones box: from the brows to the chin, two thirds of the head's width.
  const cv::Rect face(head.x + head.width / 6, head.y + head.height / 4, head.width * 2 / 3, head.height * 3 / 4);
  const cv::Rect box = headBoxOfFace(face, FaceSegmentationParams{}, s.depth_m.size());
  EXPECT_LE(box.y + box.height, face.y + face.height) << "the box ends at the chin";
  EXPECT_GE(box.y + box.height, face.y + face.height * 0.85) << "not far above it";
  EXPECT_EQ(cv::countNonZero(s.torso(box)), 0) << "no torso in the head box";
  EXPECT_GT(cv::countNonZero(s.head(box)), 0.85 * cv::countNonZero(s.head)) << "but the head, crown to chin";
  // Clipped to the image at its edges.
  const cv::Rect edge = headBoxOfFace(cv::Rect(600, 10, 80, 80), FaceSegmentationParams{}, s.depth_m.size());
  EXPECT_EQ(edge & cv::Rect(0, 0, 640, 480), edge);
}

// While the tracker holds the head, only the depth in its box is kept (and filtered): the
// torso and the wall outside it cost nothing.
TEST(FaceSegmenter, KeepsOnlyTheTrackersBoxWhileTracking) {
  const Scene s = headTorsoWall();
  FaceSegmenter segmenter;
  const cv::Rect box = cv::boundingRect(s.head);
  const SegmentedDepth out = segmenter.process(flatColour(), s.depth_m, false, false, false, box);
  EXPECT_EQ(countKept(out.raw_m, s.head), cv::countNonZero(s.head));
  cv::Mat outside(s.depth_m.size(), CV_8UC1, cv::Scalar(255));
  outside(box).setTo(0);
  EXPECT_EQ(countKept(out.raw_m, outside), 0);
  EXPECT_EQ(countKept(out.depth_m, outside), 0);
  // No box: everything before the cut (1.3 m) stays.
  const SegmentedDepth all = segmenter.process(flatColour(), s.depth_m, false, false, false);
  EXPECT_GT(countKept(all.raw_m, s.torso), 0);
}

TEST(FaceSegmenter, ParametersChangeWhileRunningAndBadOnesAreRefused) {
  FaceSegmentationParams p;
  FaceSegmenter segmenter(p);
  segmenter.setFocalLength(600.f);
  FaceSegmentationParams next = segmenter.params();
  next.z_max = 1.0f;
  next.detector.downscale = 7;  // the detector's are not reconfigurable: ignored
  segmenter.setParams(next);
  EXPECT_FLOAT_EQ(segmenter.params().z_max, 1.0f);
  EXPECT_FLOAT_EQ(segmenter.params().focal_px, 600.f);
  EXPECT_EQ(segmenter.params().detector.downscale, p.detector.downscale);
  next.z_max = -1.f;
  EXPECT_THROW(segmenter.setParams(next), std::invalid_argument);
  next.z_max = 1.2f;
  next.bilateral.sigma_c = 0.f;
  EXPECT_THROW(segmenter.setParams(next), std::invalid_argument);
  EXPECT_FLOAT_EQ(segmenter.params().z_max, 1.0f);  // the refused ones left the old ones
}

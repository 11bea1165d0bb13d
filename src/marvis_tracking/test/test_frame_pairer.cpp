#include <gtest/gtest.h>

#include "marvis_tracking/frame_pairer.hpp"

using marvis_tracking::CaptureAges;
using marvis_tracking::FramePair;
using marvis_tracking::FramePairer;
using marvis_tracking::TimedFrame;

namespace {

// A 1x1 frame whose pixel carries `tag`, to tell frames apart after pairing.
TimedFrame frame(std::uint64_t time_us, int tag) {
  return TimedFrame{time_us, cv::Mat(1, 1, CV_32SC1, cv::Scalar(tag))};
}

int tagOf(const TimedFrame& f) { return f.image.at<int>(0, 0); }

constexpr std::uint64_t kTolerance = 5000;  // 5 ms

}  // namespace

TEST(FramePairer, PairsFramesWithinTheTolerance) {
  FramePairer pairer(kTolerance);
  EXPECT_FALSE(pairer.addDepth(frame(100000, 1)));
  auto pair = pairer.addColour(frame(103000, 2));
  ASSERT_TRUE(pair);
  EXPECT_EQ(tagOf(pair->depth), 1);
  EXPECT_EQ(tagOf(pair->colour), 2);
  EXPECT_EQ(pairer.droppedCount(), 0u);
}

TEST(FramePairer, ColourFirstWorksToo) {
  FramePairer pairer(kTolerance);
  EXPECT_FALSE(pairer.addColour(frame(100000, 2)));
  auto pair = pairer.addDepth(frame(99000, 1));
  ASSERT_TRUE(pair);
  EXPECT_EQ(tagOf(pair->depth), 1);
  EXPECT_EQ(tagOf(pair->colour), 2);
}

TEST(FramePairer, DropsFramesWithoutPartner) {
  FramePairer pairer(kTolerance);
  EXPECT_FALSE(pairer.addDepth(frame(100000, 1)));
  // 33 ms later: too far from depth 1, which can never pair now.
  EXPECT_FALSE(pairer.addColour(frame(133000, 2)));
  EXPECT_EQ(pairer.droppedCount(), 1u);
  auto pair = pairer.addDepth(frame(133500, 3));
  ASSERT_TRUE(pair);
  EXPECT_EQ(tagOf(pair->depth), 3);
  EXPECT_EQ(tagOf(pair->colour), 2);
}

TEST(FramePairer, ChoosesTheClosestPartner) {
  FramePairer pairer(20000);
  EXPECT_FALSE(pairer.addColour(frame(100000, 10)));
  EXPECT_FALSE(pairer.addColour(frame(110000, 11)));
  auto pair = pairer.addDepth(frame(109000, 1));
  ASSERT_TRUE(pair);
  EXPECT_EQ(tagOf(pair->colour), 11);
  EXPECT_EQ(pairer.droppedCount(), 1u);  // colour 10 came before the pair
}

TEST(FramePairer, ExactlyAtTheToleranceStillPairs) {
  FramePairer pairer(kTolerance);
  EXPECT_FALSE(pairer.addDepth(frame(100000, 1)));
  EXPECT_TRUE(pairer.addColour(frame(105000, 2)));
  EXPECT_FALSE(pairer.addDepth(frame(200000, 3)));
  EXPECT_FALSE(pairer.addColour(frame(205001, 4)));
}

TEST(FramePairer, BoundsTheFramesWaitingForASilentStream) {
  FramePairer pairer(kTolerance, 3);
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(pairer.addDepth(frame(100000 + 33000 * i, i)));
  EXPECT_EQ(pairer.droppedCount(), 7u);
  auto pair = pairer.addColour(frame(100000 + 33000 * 9, 99));
  ASSERT_TRUE(pair);
  EXPECT_EQ(tagOf(pair->depth), 9);
}

TEST(FramePairer, ARestartedClockForgetsStaleFrames) {
  FramePairer pairer(kTolerance);
  EXPECT_FALSE(pairer.addColour(frame(9000000, 1)));
  EXPECT_FALSE(pairer.addColour(frame(1000, 2)));  // a looping recording started over
  EXPECT_EQ(pairer.droppedCount(), 1u);
  auto pair = pairer.addDepth(frame(0, 3));
  ASSERT_TRUE(pair);
  EXPECT_EQ(tagOf(pair->colour), 2);
}

TEST(FramePairer, RefusesDuplicatedAndOutOfOrderFrames) {
  FramePairer pairer(kTolerance);
  EXPECT_FALSE(pairer.addDepth(frame(100000, 1)));
  EXPECT_EQ(pairer.depthOrder(frame(100000, 2)), marvis_tracking::StampOrder::Stale);
  EXPECT_EQ(pairer.depthOrder(frame(66000, 2)), marvis_tracking::StampOrder::Stale);
  EXPECT_EQ(pairer.depthOrder(frame(133000, 2)), marvis_tracking::StampOrder::Newer);
  EXPECT_FALSE(pairer.addDepth(frame(100000, 2)));  // the same stamp again
  EXPECT_FALSE(pairer.addDepth(frame(66000, 3)));   // an older frame arriving late
  EXPECT_EQ(pairer.staleCount(), 2u);
  // The first depth frame still pairs: the stale ones neither replaced it nor reset the pairer.
  auto pair = pairer.addColour(frame(101000, 4));
  ASSERT_TRUE(pair);
  EXPECT_EQ(tagOf(pair->depth), 1);
  // A jump back by the restart gap is a restart, not a stale frame.
  EXPECT_EQ(pairer.colourOrder(frame(0, 5)), marvis_tracking::StampOrder::Stale);
  FramePairer short_gap(kTolerance, 4, 50000);
  EXPECT_FALSE(short_gap.addColour(frame(100000, 6)));
  EXPECT_EQ(short_gap.colourOrder(frame(40000, 7)), marvis_tracking::StampOrder::Restart);
}

TEST(FramePairer, PairsAStreamOfSlightlyOffsetFrames) {
  FramePairer pairer(kTolerance);
  int pairs = 0;
  for (int i = 0; i < 30; ++i) {
    const std::uint64_t t = 1000000 + 33333 * i;
    if (pairer.addDepth(frame(t, i))) ++pairs;
    auto pair = pairer.addColour(frame(t + 1200, 100 + i));
    if (pair) {
      ++pairs;
      EXPECT_EQ(tagOf(pair->depth) + 100, tagOf(pair->colour));
    }
  }
  EXPECT_EQ(pairs, 30);
  EXPECT_EQ(pairer.droppedCount(), 0u);
}

// Each image keeps its own capture time: colour exposed 12 ms after depth is 12 ms younger.
TEST(FramePairer, CaptureAgesKeepTheStreamsOffset) {
  FramePair pair;
  pair.depth.device_time_us = 1'000'000;
  pair.colour.device_time_us = 1'012'000;
  CaptureAges ages = captureAges(pair);
  EXPECT_DOUBLE_EQ(ages.depth_s, 0.012);
  EXPECT_DOUBLE_EQ(ages.colour_s, 0.0);
  std::swap(pair.depth.device_time_us, pair.colour.device_time_us);  // colour first
  ages = captureAges(pair);
  EXPECT_DOUBLE_EQ(ages.depth_s, 0.0);
  EXPECT_DOUBLE_EQ(ages.colour_s, 0.012);
}

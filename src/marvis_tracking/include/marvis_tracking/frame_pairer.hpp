// Pairs depth and colour frames whose device timestamps lie within a tolerance; frames that
// can no longer find a partner are dropped. Each stream must deliver its frames in time order.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <opencv2/core.hpp>
#include <optional>

namespace marvis_tracking {

struct TimedFrame {
  std::uint64_t device_time_us = 0;  // OpenNI2 frame timestamp (microseconds)
  cv::Mat image;
};

struct FramePair {
  TimedFrame depth;
  TimedFrame colour;
};

// How long before the pair's later frame each was captured (seconds, >= 0): a driver stamps
// each image with its own capture time (the colour camera exposes ~12 ms after the depth
// camera), so that what comes after can place a moving hand, or the head, at that instant.
struct CaptureAges {
  double depth_s = 0, colour_s = 0;
};
CaptureAges captureAges(const FramePair& pair);

class FramePairer {
 public:
  // max_waiting bounds the frames kept per stream while the other stream is silent.
  explicit FramePairer(std::uint64_t tolerance_us, std::size_t max_waiting = 4);

  // Each returns the pair this frame completes, if any.
  std::optional<FramePair> addDepth(TimedFrame frame);
  std::optional<FramePair> addColour(TimedFrame frame);

  std::size_t droppedCount() const { return dropped_; }
  void reset();

 private:
  // `own` is the queue of the stream `frame` belongs to, `other` the partner stream's.
  std::optional<TimedFrame> takePartner(const TimedFrame& frame, std::deque<TimedFrame>& own, std::int64_t& own_last_us,
                                        std::deque<TimedFrame>& other);
  void dropOlderThan(std::deque<TimedFrame>& queue, std::int64_t time_us);

  std::int64_t tolerance_us_;
  std::size_t max_waiting_;
  std::deque<TimedFrame> waiting_depth_;
  std::deque<TimedFrame> waiting_colour_;
  std::int64_t last_depth_us_ = -1;  // newest timestamp seen per stream, to notice restarts
  std::int64_t last_colour_us_ = -1;
  std::size_t dropped_ = 0;
};

}  // namespace marvis_tracking

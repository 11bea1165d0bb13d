// Pairs depth and colour frames whose device timestamps lie within a tolerance; frames that
// can no longer find a partner are dropped. Each stream should deliver its frames in time order:
// a frame not after its stream's last one (a duplicated stamp, or out of order) is refused,
// and a jump back of more than a second is taken as the device or a recording restarting.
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

// How a frame's time follows the last one of its stream.
enum class StampOrder {
  Newer,    // after the last one (or the first frame)
  Stale,    // not after it, but by less than the restart gap: duplicated or out of order
  Restart,  // back by the restart gap or more: the source started again
};

class FramePairer {
 public:
  // max_waiting bounds the frames kept per stream while the other stream is silent.
  explicit FramePairer(std::uint64_t tolerance_us, std::size_t max_waiting = 4, std::uint64_t restart_gap_us = 1000000);

  StampOrder depthOrder(const TimedFrame& frame) const { return orderAfter(last_depth_us_, frame); }
  StampOrder colourOrder(const TimedFrame& frame) const { return orderAfter(last_colour_us_, frame); }

  // Each returns the pair this frame completes, if any (none for a stale frame).
  std::optional<FramePair> addDepth(TimedFrame frame);
  std::optional<FramePair> addColour(TimedFrame frame);

  std::size_t droppedCount() const { return dropped_; }
  std::size_t droppedDepthCount() const { return dropped_depth_; }  // depth frames left without colour
  std::size_t droppedColourCount() const { return dropped_colour_; }
  std::size_t staleCount() const { return stale_; }
  void reset();

 private:
  // `own` is the queue of the stream `frame` belongs to, `other` the partner stream's.
  std::optional<TimedFrame> takePartner(const TimedFrame& frame, std::deque<TimedFrame>& own, std::int64_t& own_last_us,
                                        std::deque<TimedFrame>& other);
  void dropOlderThan(std::deque<TimedFrame>& queue, std::int64_t time_us);
  void countDropped(const std::deque<TimedFrame>& queue, std::size_t n);
  StampOrder orderAfter(std::int64_t last_us, const TimedFrame& frame) const;

  std::int64_t tolerance_us_;
  std::int64_t restart_gap_us_;
  std::size_t max_waiting_;
  std::deque<TimedFrame> waiting_depth_;
  std::deque<TimedFrame> waiting_colour_;
  std::int64_t last_depth_us_ = -1;  // newest timestamp seen per stream, to notice restarts
  std::int64_t last_colour_us_ = -1;
  std::size_t dropped_ = 0, dropped_depth_ = 0, dropped_colour_ = 0;
  std::size_t stale_ = 0;
};

}  // namespace marvis_tracking

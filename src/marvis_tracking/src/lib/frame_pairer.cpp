#include "marvis_tracking/frame_pairer.hpp"

#include <algorithm>

#include <cstdlib>

namespace marvis_tracking {
namespace {

std::int64_t timeOf(const TimedFrame& frame) { return static_cast<std::int64_t>(frame.device_time_us); }

}  // namespace

FramePairer::FramePairer(std::uint64_t tolerance_us, std::size_t max_waiting, std::uint64_t restart_gap_us)
    : tolerance_us_(static_cast<std::int64_t>(tolerance_us)),
      restart_gap_us_(static_cast<std::int64_t>(restart_gap_us)),
      max_waiting_(max_waiting > 0 ? max_waiting : 1) {}

StampOrder FramePairer::orderAfter(std::int64_t last_us, const TimedFrame& frame) const {
  const std::int64_t t = timeOf(frame);
  if (last_us < 0 || t > last_us) return StampOrder::Newer;
  return last_us - t < restart_gap_us_ ? StampOrder::Stale : StampOrder::Restart;
}

void FramePairer::reset() {
  waiting_depth_.clear();
  waiting_colour_.clear();
  last_depth_us_ = -1;
  last_colour_us_ = -1;
}

CaptureAges captureAges(const FramePair& pair) {
  const std::uint64_t newest = std::max(pair.depth.device_time_us, pair.colour.device_time_us);
  return {double(newest - pair.depth.device_time_us) * 1e-6, double(newest - pair.colour.device_time_us) * 1e-6};
}

std::optional<FramePair> FramePairer::addDepth(TimedFrame frame) {
  auto colour = takePartner(frame, waiting_depth_, last_depth_us_, waiting_colour_);
  if (!colour) return std::nullopt;
  return FramePair{std::move(frame), std::move(*colour)};
}

std::optional<FramePair> FramePairer::addColour(TimedFrame frame) {
  auto depth = takePartner(frame, waiting_colour_, last_colour_us_, waiting_depth_);
  if (!depth) return std::nullopt;
  return FramePair{std::move(*depth), std::move(frame)};
}

void FramePairer::countDropped(const std::deque<TimedFrame>& queue, std::size_t n) {
  dropped_ += n;
  (&queue == &waiting_depth_ ? dropped_depth_ : dropped_colour_) += n;
}

void FramePairer::dropOlderThan(std::deque<TimedFrame>& queue, std::int64_t time_us) {
  while (!queue.empty() && timeOf(queue.front()) < time_us) {
    queue.pop_front();
    countDropped(queue, 1);
  }
}

std::optional<TimedFrame> FramePairer::takePartner(const TimedFrame& frame, std::deque<TimedFrame>& own,
                                                   std::int64_t& own_last_us, std::deque<TimedFrame>& other) {
  const std::int64_t t = timeOf(frame);
  const StampOrder order = orderAfter(own_last_us, frame);
  // A second image for a time already seen, or one older: pairing it would reorder the stream.
  if (order == StampOrder::Stale) {
    ++stale_;
    return std::nullopt;
  }
  // Time went back far: the device or a looping recording restarted; waiting frames are stale.
  if (order == StampOrder::Restart) {
    countDropped(own, own.size());
    countDropped(other, other.size());
    reset();
  }
  own_last_us = t;
  // Partner frames this old cannot pair with this frame nor any later one of this stream.
  dropOlderThan(other, t - tolerance_us_);

  std::size_t best = other.size();
  for (std::size_t i = 0; i < other.size(); ++i) {
    const std::int64_t gap = std::llabs(timeOf(other[i]) - t);
    if (gap <= tolerance_us_ && (best == other.size() || gap < std::llabs(timeOf(other[best]) - t))) best = i;
  }
  if (best == other.size()) {
    own.push_back(frame);
    if (own.size() > max_waiting_) {
      own.pop_front();
      countDropped(own, 1);
    }
    return std::nullopt;
  }
  // Pairs come out in time order: whatever waits from before this pair is given up.
  countDropped(other, best);
  countDropped(own, own.size());
  own.clear();
  TimedFrame partner = std::move(other[best]);
  other.erase(other.begin(), other.begin() + static_cast<std::ptrdiff_t>(best) + 1);
  return partner;
}

}  // namespace marvis_tracking

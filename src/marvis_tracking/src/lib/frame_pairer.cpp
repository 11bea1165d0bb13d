#include "marvis_tracking/frame_pairer.hpp"

#include <algorithm>

#include <cstdlib>

namespace marvis_tracking {
namespace {

std::int64_t timeOf(const TimedFrame& frame) { return static_cast<std::int64_t>(frame.device_time_us); }

}  // namespace

FramePairer::FramePairer(std::uint64_t tolerance_us, std::size_t max_waiting)
    : tolerance_us_(static_cast<std::int64_t>(tolerance_us)), max_waiting_(max_waiting > 0 ? max_waiting : 1) {}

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

void FramePairer::dropOlderThan(std::deque<TimedFrame>& queue, std::int64_t time_us) {
  while (!queue.empty() && timeOf(queue.front()) < time_us) {
    queue.pop_front();
    ++dropped_;
  }
}

std::optional<TimedFrame> FramePairer::takePartner(const TimedFrame& frame, std::deque<TimedFrame>& own,
                                                   std::int64_t& own_last_us, std::deque<TimedFrame>& other) {
  const std::int64_t t = timeOf(frame);
  // Time went back: the device or a looping recording restarted; waiting frames are stale.
  if (t < own_last_us) {
    dropped_ += own.size() + other.size();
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
      ++dropped_;
    }
    return std::nullopt;
  }
  // Pairs come out in time order: whatever waits from before this pair is given up.
  dropped_ += best + own.size();
  own.clear();
  TimedFrame partner = std::move(other[best]);
  other.erase(other.begin(), other.begin() + static_cast<std::ptrdiff_t>(best) + 1);
  return partner;
}

}  // namespace marvis_tracking

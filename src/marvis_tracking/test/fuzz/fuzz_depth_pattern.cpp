// Fuzz target: a depth pattern file (.depthpattern, loadDepthPattern, as the Rectify nodelet's
// ~depth_pattern and the benchmarks' --depth-pattern read it): loaded or refused with a
// reason, never allocating more than the file holds; a loaded pattern is taken off a depth
// image of its size and leaves no reading invented where there was none.
#include <marvis_msgs/fuzz_target.h>

#include <cmath>

#include "marvis_tracking/depth_pattern.hpp"

MARVIS_FUZZ_TARGET {
  using namespace marvis_tracking;
  const marvis::fuzz::InputFile file(data, size, ".depthpattern");
  const auto loaded = loadDepthPattern(file.path());
  if (!loaded) {
    MARVIS_FUZZ_CHECK(!loaded.error().empty(), "a refusal says why");
    return 0;
  }
  const DepthPattern& p = loaded.value();
  MARVIS_FUZZ_CHECK(p.width > 0 && p.height > 0 && p.offset_m.cols == p.width && p.slope.rows == p.height,
                    "a loaded pattern has its size");
  MARVIS_FUZZ_CHECK(std::size_t(p.width) * std::size_t(p.height) * 8 <= size, "no more pixels than the file holds");
  cv::Mat depth(p.height, p.width, CV_16UC1, cv::Scalar(800));
  depth.at<uint16_t>(0, 0) = 0;
  const cv::Mat out = removeDepthPattern(p, depth);
  MARVIS_FUZZ_CHECK(out.at<uint16_t>(0, 0) == 0, "no reading stays none");
  cv::Mat metres(p.height, p.width, CV_32FC1, cv::Scalar(0.8f));
  metres.at<float>(0, 0) = NAN;
  const cv::Mat out_m = removeDepthPattern(p, metres);
  MARVIS_FUZZ_CHECK(std::isnan(out_m.at<float>(0, 0)), "no reading stays none");
  return 0;
}

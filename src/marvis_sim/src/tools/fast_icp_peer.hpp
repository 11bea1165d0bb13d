// OpenCV's FastICPOdometry as the benchmarks run it: with OpenCV's defaults or with our gates,
// each frame's pyramids built once. bench_tracking_peers scores its trajectory;
// bench_tracking times it beside ours in one process, frame by frame.
#pragma once

#include "marvis_tracking/face_segmentation.hpp"

#include <opencv2/core.hpp>
#include <opencv2/rgbd.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace marvis_sim {

constexpr double kPeerDepthMaxM = 1.3;  // the seed's background cut: beyond it is not the head

// A frame's depth (mm) kept only where our segmentation keeps the head while the model is
// built (the face's head box and depth band): the peers track the head ours is given, not a
// body or a chair that does not turn with it.
inline cv::Mat headOnlyDepthMm(marvis_tracking::FaceSegmenter& segmenter, const cv::Mat& rgb, const cv::Mat& depth_mm) {
  cv::Mat head = depth_mm.clone();
  head.setTo(0, segmenter.process(rgb, depth_mm, true).raw_m <= 0);
  return head;
}

// FastICPOdometry's parameters. OpenCV's defaults (70 mm, 30 deg, its own iteration counts)
// are run as OpenCV ships them; ours tighten the correspondence gates for a head at 0.7 m
// moving a few mm per frame (the gates our ICP uses: 10 mm, 20 deg).
struct FastIcpParams {
  std::string name = "ours";
  bool opencv_defaults = false;  // construct with the camera matrix alone
  double max_dist_diff_m = 0.01;
  double angle_threshold_deg = 20;
  double sigma_depth_m = 0.04, sigma_spatial_px = 4.5;
  int kernel_size = 7;
  std::vector<int> iterations = {10, 5, 4};  // finest level first
};

inline FastIcpParams openCvDefaultFastIcpParams() {
  FastIcpParams p;
  p.name = "opencv";
  p.opencv_defaults = true;
  return p;
}

// FastICPOdometry that builds each frame's point and normal pyramids once. OpenCV's
// compute() calls prepareFrameCache on both frames, and FastICPOdometry's rebuilds them every
// time, so a frame would be prepared as the current frame, then again as the previous one.
class PreparedOnceFastIcp : public cv::rgbd::FastICPOdometry {
 public:
  using cv::rgbd::FastICPOdometry::FastICPOdometry;
  cv::Size prepareFrameCache(cv::Ptr<cv::rgbd::OdometryFrame>& frame, int cache_type) const override {
    const std::size_t levels = getIterationCounts().total();
    if (!frame->depth.empty() && frame->pyramidCloud.size() == levels && frame->pyramidNormals.size() == levels)
      return frame->depth.size();
    return cv::rgbd::FastICPOdometry::prepareFrameCache(frame, cache_type);
  }
};

inline cv::Ptr<cv::rgbd::FastICPOdometry> makeFastIcp(const FastIcpParams& p, const cv::Matx33d& K) {
  if (p.opencv_defaults) return cv::makePtr<PreparedOnceFastIcp>(cv::Mat(K));
  return cv::makePtr<PreparedOnceFastIcp>(cv::Mat(K), float(p.max_dist_diff_m),
                                          float(p.angle_threshold_deg * CV_PI / 180.0), float(p.sigma_depth_m),
                                          float(p.sigma_spatial_px), p.kernel_size, p.iterations);
}

// Metres with everything beyond the cut removed (0 = no reading), as FastICPOdometry wants.
inline cv::Mat depthMetresWithin(const cv::Mat& depth_mm, double max_m) {
  cv::Mat m(depth_mm.size(), CV_32FC1);
  for (int y = 0; y < depth_mm.rows; ++y)
    for (int x = 0; x < depth_mm.cols; ++x) {
      const float z = float(depth_mm.at<std::uint16_t>(y, x)) * 0.001f;
      m.at<float>(y, x) = z <= max_m ? z : 0.0f;
    }
  return m;
}

}  // namespace marvis_sim

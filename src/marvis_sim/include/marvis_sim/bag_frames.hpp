// RGB-D frames of a recording (rosbag), read in time order without exposing ROS types:
// colour, registered depth, the depth camera's intrinsics and, where the bag has it, the
// ground-truth head pose, paired by their header stamps.
#pragma once

#include "marvis_tracking/depth_pattern.hpp"
#include "marvis_tracking/depth_preprocessing.hpp"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstddef>
#include <memory>
#include <string>

namespace marvis_sim {

struct RgbdFrame {
  double stamp = 0;                       // seconds: the depth image's (and the ground truth's)
  double rgb_stamp = 0;                   // the colour image's: equal, or up to kMaxColourDepthGap off
  cv::Mat rgb;                            // CV_8UC3, RGB order
  cv::Mat depth_mm;                       // CV_16UC1, registered to rgb, 0 = no reading
  double fx = 0, fy = 0, cx = 0, cy = 0;  // the rectified camera's, from the depth camera_info
  int width = 0, height = 0;
  bool has_ground_truth = false;
  Eigen::Isometry3d camera_from_head_gt = Eigen::Isometry3d::Identity();  // patient_head_gt in the colour optical frame
};

// Topics as the recordings and depth_capture publish them.
struct BagTopics {
  std::string rgb = "/camera/rgb/image_raw";
  std::string depth = "/camera/depth_registered/image_raw";
  std::string depth_info = "/camera/depth_registered/camera_info";
  std::string ground_truth = "/marvis/ground_truth/head_pose";
};

// A colour image stamped this close to a depth image (seconds) pairs with it when none has
// the depth's exact stamp: a sensor (or --realism real) whose colour is not captured at the
// same instant as depth, as approximate time sync pairs them.
constexpr double kMaxColourDepthGap = 0.017;

// Streams the complete frames (depth and depth camera_info with one stamp, the colour with
// that stamp or the nearest within kMaxColourDepthGap) of a bag in stamp order; at most a
// few frames are held in memory. A frame gets its ground truth from the pose with the depth's stamp; frames without one
// have has_ground_truth false. Incomplete stamps (a lost image) are skipped. Colour may be rgb8/bgr8/rgba8/bgra8/mono8,
// depth 16UC1 (mm) or 32FC1 (m). Images of a lens with distortion are rectified into the
// pinhole camera of the camera_info's P, as the graph's Rectify nodelets do, and the frame's
// intrinsics are P's (rectify false: the raw images, and K, as a node that ignored the lens).
// The depth camera's intrinsics of a frame, as the tracking library takes them.
inline marvis::PinholeCameraf intrinsicsOf(const RgbdFrame& f) {
  marvis::PinholeCameraf K;
  K.fx = float(f.fx), K.fy = float(f.fy), K.cx = float(f.cx), K.cy = float(f.cy);
  K.width = f.width, K.height = f.height;
  return K;
}

// `key: value` from the sidecar generate_recording writes beside a bag (NAME.yaml for
// NAME.bag); "" when the sidecar or the key is missing.
std::string sidecarValue(const std::string& bag_path, const std::string& key);
// The lighting environment a recording was made under: the sidecar's HDR file name without
// folder and extension ("wells"); "" when not recorded.
std::string sidecarEnvironment(const std::string& bag_path);

class BagFrameReader {
 public:
  // Throws std::runtime_error (naming the bag and what is wrong) when the bag cannot be
  // opened or has no colour, depth or depth camera_info messages.
  // depth_pattern: the sensor's fixed depth error, taken off each raw depth image before it
  // is rectified, as the graph's Rectify nodelet does with its ~depth_pattern (none: empty).
  explicit BagFrameReader(const std::string& bag_path, const BagTopics& topics = {}, bool rectify = true,
                          const marvis_tracking::DepthPattern& depth_pattern = {});
  ~BagFrameReader();
  BagFrameReader(const BagFrameReader&) = delete;
  BagFrameReader& operator=(const BagFrameReader&) = delete;

  std::size_t size() const;     // number of complete frames (counted when opened)
  bool next(RgbdFrame& frame);  // the next complete frame in stamp order; false at the end
  const std::string& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace marvis_sim

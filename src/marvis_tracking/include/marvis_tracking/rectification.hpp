// Undistortion of a camera's images (REP 104's "rect"): colour and registered depth of a lens
// with plumb_bob distortion, remapped into the distortion-free pinhole camera of the
// camera_info's P, as image_proc's rectify does, so that every later stage (segmentation,
// tracking, rendering, the overlay) may treat the camera as an ideal pinhole.
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <cstddef>
#include <vector>

#include "marvis_tracking/depth_preprocessing.hpp"
#include "marvis_tracking/result.hpp"

namespace marvis_tracking {

// A camera as sensor_msgs/CameraInfo describes it (row-major K and P; D plumb_bob:
// k1, k2, p1, p2[, k3]). P all zero: the rectified camera is K.
struct CameraCalibration {
  int width = 0, height = 0;
  std::array<double, 9> K{};
  std::vector<double> D;
  std::array<double, 12> P{};

  bool operator==(const CameraCalibration& o) const {
    return width == o.width && height == o.height && K == o.K && D == o.D && P == o.P;
  }
};

// The pinhole camera that rectified images are in: P's focal lengths and principal point
// (K's when P is empty).
PinholeCameraf rectifiedIntrinsics(const CameraCalibration& camera);

// True when the images need no remap: no distortion, and P's camera is K's.
bool isRectified(const CameraCalibration& camera);

// Largest camera a Rectifier accepts (64 Mpixel; its maps take 8 bytes a pixel).
constexpr std::size_t kMaxRectifiedPixels = std::size_t(1) << 26;

class Rectifier {
 public:
  // Fails (saying why) on a size that is not positive or over kMaxRectifiedPixels, a K or P
  // without focal lengths, a D that is not plumb_bob's 4, 5 or 8 coefficients or not finite.
  static Result<Rectifier> create(const CameraCalibration& camera);

  // An image of the raw camera's size, seen by the rectified camera. Depth (CV_16UC1 mm or
  // CV_32FC1 m) is interpolated bilinearly where the four raw pixels around a ray lie on one
  // surface (within 3 % of each other), and takes the nearest raw pixel elsewhere:
  // interpolating there would invent depths between a head and the wall behind it. Where no
  // raw pixel maps, depth is 0 (16UC1) or NaN (32FC1, REP 118). Colour is interpolated
  // bilinearly (nearest: for labels), black outside. Throws std::invalid_argument on another size.
  cv::Mat rectifyDepth(const cv::Mat& depth) const;
  cv::Mat rectifyColour(const cv::Mat& image, bool nearest = false) const;

  bool identity() const { return identity_; }  // images pass unchanged (no copy)
  const PinholeCameraf& intrinsics() const { return intrinsics_; }
  const CameraCalibration& camera() const { return camera_; }

 private:
  void checkSize(const cv::Mat& image, const char* what) const;  // throws on another size
  cv::Mat remap(const cv::Mat& image, int interpolation, const cv::Scalar& outside) const;

  CameraCalibration camera_;
  PinholeCameraf intrinsics_;
  bool identity_ = true;
  cv::Mat map_x_, map_y_;  // CV_32FC1: raw pixel of each rectified pixel
};

}  // namespace marvis_tracking

// The depth sensor's fixed error per pixel, calibrated from views of a flat wall and removed
// from every raw depth image before rectification (as CLAMS, Teichman et al. 2013, removes a
// Kinect's depth distortion). A structured-light sensor adds to each reading, besides noise
// that changes every frame, an error that belongs to the pixel: a low-frequency pattern and
// row banding, the same every frame, that averaging in the model does not remove and that
// biases every ICP step alike, so a scan drifts. Its size grows with range, so each pixel
// holds a line in range: error(z) = offset + slope * z, z clamped to the walls' range.
#pragma once

#include <opencv2/core.hpp>

#include <string>

#include "marvis_tracking/rectification.hpp"
#include "marvis_tracking/result.hpp"

namespace marvis_tracking {

struct DepthPattern {
  int width = 0, height = 0;
  float z_min_m = 0, z_max_m = 0;  // the range of the walls it was calibrated on
  cv::Mat offset_m;                // CV_32FC1, metres
  cv::Mat slope;                   // CV_32FC1, metres per metre of range
  int walls = 0;                   // views it was calibrated from

  bool empty() const { return offset_m.empty(); }
  // The error the sensor adds at pixel (x, y) reading range z (metres).
  float errorAt(int x, int y, float z_m) const;
};

// The raw depth image (CV_16UC1 mm or CV_32FC1 m, of the pattern's size) with the pattern
// taken off each reading; no reading (0, NaN) stays none. 16UC1 stays millimetres (rounded:
// 0.3 mm of noise, a quarter of the sensor's own). An empty pattern returns the image itself.
// Throws std::invalid_argument on another size or type.
cv::Mat removeDepthPattern(const DepthPattern& pattern, const cv::Mat& raw_depth);

// A file of its own ("MARVISDP" 1, sizes, range, then both maps, little-endian floats).
// Saving writes a temporary file and renames it (the previous file survives a failure).
Result<DepthPattern> loadDepthPattern(const std::string& path);
Result<bool> saveDepthPattern(const DepthPattern& pattern, const std::string& path);

// The plane found in one view of the wall.
struct WallFit {
  double distance_m = 0;  // from the camera to the plane
  double tilt_deg = 0;    // of its normal from the optical axis
  double rms_mm = 0;      // of the readings about it (noise and pattern together)
  int points = 0;         // readings fitted (the rest were off the wall)
};

class DepthPatternCalibrator {
 public:
  // camera: the raw depth camera (its D: readings are placed on their undistorted rays).
  static Result<DepthPatternCalibrator> create(const CameraCalibration& raw_camera);

  // One raw depth image (CV_16UC1 mm or CV_32FC1 m) of a flat wall that fills most of the
  // view: fits its plane robustly and adds each reading's error from it. Fails (saying why,
  // nothing added) on another size or type, too few readings, or no plane that most of them
  // lie on (not a wall).
  Result<WallFit> add(const cv::Mat& raw_depth);

  // The pattern from the walls added so far: a pixel seen on fewer than min_walls of them
  // gets none. Fails when no pixel has enough, or the walls span no range at all.
  Result<DepthPattern> finish(int min_walls = 20) const;

  int walls() const { return walls_; }

 private:
  CameraCalibration camera_;
  cv::Mat rays_;                     // CV_32FC2: each raw pixel's ray (x/z, y/z)
  cv::Mat n_, sz_, szz_, se_, sze_;  // CV_64FC1 sums per pixel: count, z, z^2, error, z*error
  double z_min_ = 1e9, z_max_ = 0;
  int walls_ = 0;
};

}  // namespace marvis_tracking

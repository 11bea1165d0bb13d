// Settings of the RGB-D capture, checked before any device is touched, so that a typo in a
// launch file gives a clear sentence instead of a device error later.
#pragma once

#include <string>
#include <vector>

namespace marvis_tracking {

struct StreamMode {
  int width = 640;
  int height = 480;
  int fps = 30;
};

struct CaptureConfig {
  std::string device_id;  // "" or "#N", serial number, URI or .oni file: see device_id.hpp
  StreamMode colour;
  StreamMode depth;
  bool depth_registration = true;  // the device maps depth into the colour camera
  std::string colour_frame_id = "camera_rgb_optical_frame";
  std::string depth_frame_id = "camera_depth_optical_frame";
  std::string colour_camera_info_url;  // camera_info_manager URL; empty: intrinsics from FOV
  std::string depth_camera_info_url;
  double retry_period_s = 3.0;      // wait between attempts to open a missing device
  double sync_tolerance_s = 0.015;  // largest depth/colour timestamp gap within a pair
  double frame_timeout_s = 3.0;     // an open device silent this long counts as lost

  // One sentence per problem found; empty when the config is usable.
  std::vector<std::string> validate() const;
};

// Joins validate()'s sentences into one line for a log.
std::string joinErrors(const std::vector<std::string>& errors);

// What is wrong with a calibration file (camera_calibration_parsers' YAML, as
// camera_info_manager reads a file:// URL), or "" when it can be read. That parser asserts,
// aborting the whole process, on a camera, rectification or projection matrix of another shape
// than 3x3, 3x3 and 3x4: this check refuses such a file first, saying why.
std::string calibrationFileProblem(const std::string& path);

}  // namespace marvis_tracking

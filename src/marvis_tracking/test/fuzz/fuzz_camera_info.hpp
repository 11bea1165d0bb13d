// A camera_info as the nodelets use it: the rectified camera (marvis_msgs::rectifiedCamera),
// and the Rectifier built from it, which then rectifies an image of the camera's size.
#pragma once

#include <marvis_msgs/camera_info.h>
#include <marvis_msgs/fuzz_target.h>

#include <cmath>

#include "marvis_tracking/camera_calibration_msg.hpp"
#include "marvis_tracking/rectification.hpp"

namespace marvis_tracking::fuzz {

inline void useCameraInfo(const sensor_msgs::CameraInfo& info) {
  const marvis::PinholeCamera camera = marvis_msgs::rectifiedCamera(info);
  if (camera.valid())
    MARVIS_FUZZ_CHECK(std::isfinite(camera.fx) && std::isfinite(camera.cx) && camera.fx > 0 && camera.fy > 0,
                      "a valid camera has finite positive focal lengths");
  const auto rectifier = Rectifier::create(calibrationOf(info));
  if (!rectifier) return;  // refused, saying why
  const Rectifier& r = rectifier.value();
  const int w = int(info.width), h = int(info.height);
  MARVIS_FUZZ_CHECK(w > 0 && h > 0, "a rectifier has a size");
  if (std::size_t(w) * h > 64 * 64) return;  // larger ones cost time, not coverage
  const cv::Mat depth = r.rectifyDepth(cv::Mat(h, w, CV_16UC1, cv::Scalar(800)));
  const cv::Mat colour = r.rectifyColour(cv::Mat(h, w, CV_8UC3, cv::Scalar(10, 20, 30)));
  MARVIS_FUZZ_CHECK(depth.size() == cv::Size(w, h) && colour.size() == cv::Size(w, h), "rectified at the raw size");
}

}  // namespace marvis_tracking::fuzz

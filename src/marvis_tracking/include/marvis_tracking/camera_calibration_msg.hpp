// sensor_msgs/CameraInfo -> CameraCalibration, for the nodelets and tools that hand ROS
// camera_infos to the ROS-free Rectifier (the library itself does not see ROS types).
#pragma once

#include <sensor_msgs/CameraInfo.h>

#include <algorithm>

#include "marvis_tracking/rectification.hpp"

namespace marvis_tracking {

inline CameraCalibration calibrationOf(const sensor_msgs::CameraInfo& info) {
  CameraCalibration c;
  c.width = int(info.width), c.height = int(info.height);
  std::copy(info.K.begin(), info.K.end(), c.K.begin());
  std::copy(info.P.begin(), info.P.end(), c.P.begin());
  c.D = info.D;
  return c;
}

}  // namespace marvis_tracking

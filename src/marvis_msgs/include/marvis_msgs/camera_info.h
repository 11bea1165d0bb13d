// The camera that a node's images are in, from their sensor_msgs/CameraInfo. MARVIS's nodes
// consume rectified images (image_rect, image_rect_color: marvis_tracking/Rectify removes the
// lens distortion), whose camera is the ideal pinhole of P (REP 104, as image_geometry's
// PinholeCameraModel projects rectified points); P is K for a camera without distortion, and
// some drivers leave P empty, then K serves.
#pragma once

#include <sensor_msgs/CameraInfo.h>

#include "marvis_msgs/pinhole_camera.h"

namespace marvis_msgs {

// The camera of the rectified images: P's pinhole (K's when P is empty), at the camera_info's
// size. The one conversion from camera_info to the camera model every package uses.
inline marvis::PinholeCamera rectifiedCamera(const sensor_msgs::CameraInfo& info) {
  const bool has_p = info.P[0] > 0 && info.P[5] > 0;
  return {int(info.width),
          int(info.height),
          has_p ? info.P[0] : info.K[0],
          has_p ? info.P[5] : info.K[4],
          has_p ? info.P[2] : info.K[2],
          has_p ? info.P[6] : info.K[5]};
}

// The camera_info of the rectified images: K is P's pinhole, no distortion, R the identity.
inline sensor_msgs::CameraInfo rectifiedCameraInfo(const sensor_msgs::CameraInfo& info) {
  sensor_msgs::CameraInfo out = info;
  const marvis::PinholeCamera p = rectifiedCamera(info);
  out.K = {p.fx, 0, p.cx, 0, p.fy, p.cy, 0, 0, 1};
  out.D.assign(info.D.empty() ? 5 : info.D.size(), 0.0);
  if (out.distortion_model.empty()) out.distortion_model = "plumb_bob";
  out.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  out.P = {p.fx, 0, p.cx, info.P[3], 0, p.fy, p.cy, info.P[7], 0, 0, 1, 0};
  return out;
}

}  // namespace marvis_msgs

// Pinhole intrinsics of a camera without a calibration file, from the field of view that the
// OpenNI2 driver reports. The nodelet turns this into sensor_msgs/CameraInfo.
#pragma once

#include <array>

#include "marvis_msgs/pinhole_camera.h"
#include "marvis_tracking/result.hpp"

namespace marvis_tracking {

using marvis::PinholeCamera;  // the one camera model (marvis_msgs/pinhole_camera.h)

// camera_info's K (row-major 3x3) and P (row-major 3x4, no stereo baseline) of the camera.
std::array<double, 9> cameraMatrix(const PinholeCamera& k);
std::array<double, 12> projectionMatrix(const PinholeCamera& k);

// fx = width / (2 tan(hfov / 2)), fy = height / (2 tan(vfov / 2)); the principal point is
// cx = width / 2, cy = height / 2, the Kinect defaults the dissertation assumes (320, 240 at 640x480).
// Fails when the size or a field of view (radians, in (0, pi)) is unusable.
Result<PinholeCamera> intrinsicsFromFov(int width, int height, double hfov_rad, double vfov_rad);

// The dissertation's defaults for a Kinect-class sensor, fx = fy = 525 at 640x480, scaled to the
// size: used when a device reports no field of view (some .oni recordings).
PinholeCamera nominalKinectIntrinsics(int width, int height);

}  // namespace marvis_tracking

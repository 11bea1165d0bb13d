// The static tf frames of an OpenNI camera as rgbd_launch publishes them:
//   <camera>_link -> <camera>_rgb_frame   (y = -0.045 m) -> <camera>_rgb_optical_frame
//   <camera>_link -> <camera>_depth_frame (y = -0.020 m) -> <camera>_depth_optical_frame
// optical frames: z forward, x right, y down (REP 103), i.e. rpy(-pi/2, 0, -pi/2).
#pragma once

#include <array>
#include <string>
#include <vector>

namespace marvis_tracking {

struct StaticTransform {
  std::string parent;
  std::string child;
  std::array<double, 3> translation{};    // metres, in the parent frame
  std::array<double, 4> rotation_xyzw{};  // unit quaternion
};

std::vector<StaticTransform> cameraTfLayout(const std::string& camera = "camera");

// Fixed-axis roll about x, then pitch about y, then yaw about z (as tf's setRPY).
std::array<double, 4> quaternionFromRpy(double roll, double pitch, double yaw);

}  // namespace marvis_tracking

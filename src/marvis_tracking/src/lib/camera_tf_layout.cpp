#include "marvis_tracking/camera_tf_layout.hpp"

#include <cmath>

namespace marvis_tracking {
namespace {

constexpr double kHalfPi = 1.57079632679489661923;

}  // namespace

std::array<double, 4> quaternionFromRpy(double roll, double pitch, double yaw) {
  const double cr = std::cos(roll / 2), sr = std::sin(roll / 2);
  const double cp = std::cos(pitch / 2), sp = std::sin(pitch / 2);
  const double cy = std::cos(yaw / 2), sy = std::sin(yaw / 2);
  return {sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
          cr * cp * cy + sr * sp * sy};
}

std::vector<StaticTransform> cameraTfLayout(const std::string& camera) {
  const std::array<double, 4> identity{0, 0, 0, 1};
  const auto optical = quaternionFromRpy(-kHalfPi, 0.0, -kHalfPi);
  const std::string link = camera + "_link";
  return {
      {link, camera + "_rgb_frame", {0.0, -0.045, 0.0}, identity},
      {camera + "_rgb_frame", camera + "_rgb_optical_frame", {0.0, 0.0, 0.0}, optical},
      {link, camera + "_depth_frame", {0.0, -0.02, 0.0}, identity},
      {camera + "_depth_frame", camera + "_depth_optical_frame", {0.0, 0.0, 0.0}, optical},
  };
}

}  // namespace marvis_tracking

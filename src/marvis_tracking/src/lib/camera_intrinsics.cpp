#include "marvis_tracking/camera_intrinsics.hpp"

#include <cmath>
#include <string>

namespace marvis_tracking {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool usableFov(double fov_rad) { return std::isfinite(fov_rad) && fov_rad > 0.0 && fov_rad < kPi; }

PinholeCamera centred(int width, int height, double fx, double fy) {
  PinholeCamera k;
  k.width = width;
  k.height = height;
  k.fx = fx;
  k.fy = fy;
  k.cx = width / 2.0;
  k.cy = height / 2.0;
  return k;
}

}  // namespace

std::array<double, 9> cameraMatrix(const PinholeCamera& k) { return {k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1}; }

std::array<double, 12> projectionMatrix(const PinholeCamera& k) {
  return {k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0};
}

Result<PinholeCamera> intrinsicsFromFov(int width, int height, double hfov_rad, double vfov_rad) {
  if (width <= 0 || height <= 0)
    return Result<PinholeCamera>::failure("image size " + std::to_string(width) + "x" + std::to_string(height) +
                                          " is not positive");
  if (!usableFov(hfov_rad) || !usableFov(vfov_rad))
    return Result<PinholeCamera>::failure("field of view " + std::to_string(hfov_rad) + " x " +
                                          std::to_string(vfov_rad) + " rad is not usable (each must lie in (0, pi))");
  return centred(width, height, width / (2.0 * std::tan(hfov_rad / 2.0)), height / (2.0 * std::tan(vfov_rad / 2.0)));
}

PinholeCamera nominalKinectIntrinsics(int width, int height) {
  const double f = 525.0 * width / 640.0;
  return centred(width, height, f, f);
}

}  // namespace marvis_tracking

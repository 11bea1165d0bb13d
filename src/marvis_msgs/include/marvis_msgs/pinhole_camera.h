// The one pinhole camera model of MARVIS, for every package (tracking, rendering, lighting, the
// simulator and the benchmarks): an image's size and its intrinsics in pixels, pixel (0, 0)'s
// centre at (0, 0) as in OpenCV and camera_info. It is the camera of a rectified image (REP
// 104: P's pinhole), so it has no lens distortion; the distortion of a raw image lives with
// the rectification (marvis_tracking/rectification.hpp) and with the simulator's lens. Plain
// C++ without ROS, so that the ROS-free libraries and a CUDA back end can take it by value.
// Scalar double, or float for the tracker's per-pixel kernels (as Eigen's Matrix3d and
// Matrix3f); cast() converts.
#pragma once

#include <cmath>

namespace marvis {

template <class T>
struct BasicPinholeCamera {
  int width = 0, height = 0;  // pixels; 0 where only the intrinsics are known
  T fx = 0, fy = 0, cx = 0, cy = 0;

  // The intrinsics are known: finite positive focal lengths and a finite principal point (a
  // camera_info of infinities or NaN is not a camera; found by fuzz_camera_info).
  bool valid() const {
    return fx > 0 && fy > 0 && std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy);
  }

  // The camera of pyramid level `l`, each level halving the resolution; pixel centres stay
  // where they were (x_next = (x + 0.5) / 2 - 0.5).
  BasicPinholeCamera level(int l) const {
    BasicPinholeCamera k = *this;
    for (int i = 0; i < l; ++i) {
      k.fx /= 2;
      k.fy /= 2;
      k.cx = (k.cx + T(0.5)) / 2 - T(0.5);
      k.cy = (k.cy + T(0.5)) / 2 - T(0.5);
      k.width /= 2;
      k.height /= 2;
    }
    return k;
  }

  template <class U>
  BasicPinholeCamera<U> cast() const {
    return {width, height, U(fx), U(fy), U(cx), U(cy)};
  }

  bool operator==(const BasicPinholeCamera& o) const {
    return width == o.width && height == o.height && fx == o.fx && fy == o.fy && cx == o.cx && cy == o.cy;
  }
  bool operator!=(const BasicPinholeCamera& o) const { return !(*this == o); }
};

using PinholeCamera = BasicPinholeCamera<double>;
using PinholeCameraf = BasicPinholeCamera<float>;

}  // namespace marvis

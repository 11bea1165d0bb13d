#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "marvis_tracking/camera_tf_layout.hpp"

using marvis_tracking::cameraTfLayout;
using marvis_tracking::quaternionFromRpy;
using marvis_tracking::StaticTransform;

namespace {

// v rotated by the unit quaternion q = (x, y, z, w).
std::array<double, 3> rotate(const std::array<double, 4>& q, const std::array<double, 3>& v) {
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  const double R[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                          {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                          {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
  return {R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2], R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2],
          R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2]};
}

const StaticTransform& find(const std::vector<StaticTransform>& layout, const std::string& child) {
  for (const auto& t : layout)
    if (t.child == child) return t;
  throw std::runtime_error("no transform to " + child);
}

void expectNear(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], 1e-12) << "component " << i;
}

}  // namespace

TEST(CameraTfLayout, FramesAndOffsetsOfRgbdLaunch) {
  const auto layout = cameraTfLayout("camera");
  ASSERT_EQ(layout.size(), 4u);
  const auto& rgb = find(layout, "camera_rgb_frame");
  EXPECT_EQ(rgb.parent, "camera_link");
  expectNear(rgb.translation, {0.0, -0.045, 0.0});
  const auto& depth = find(layout, "camera_depth_frame");
  EXPECT_EQ(depth.parent, "camera_link");
  expectNear(depth.translation, {0.0, -0.02, 0.0});
  EXPECT_EQ(find(layout, "camera_rgb_optical_frame").parent, "camera_rgb_frame");
  EXPECT_EQ(find(layout, "camera_depth_optical_frame").parent, "camera_depth_frame");
}

TEST(CameraTfLayout, OpticalFramesLookAlongTheLinksX) {
  // REP 103: optical z (forward) = body x, optical x (right) = body -y, optical y (down) = body -z.
  const auto layout = cameraTfLayout();  // held: a reference into a temporary one dangled (ASan)
  for (const std::string optical : {"camera_rgb_optical_frame", "camera_depth_optical_frame"}) {
    const auto& q = find(layout, optical).rotation_xyzw;
    expectNear(rotate(q, {0, 0, 1}), {1, 0, 0});
    expectNear(rotate(q, {1, 0, 0}), {0, -1, 0});
    expectNear(rotate(q, {0, 1, 0}), {0, 0, -1});
  }
}

TEST(QuaternionFromRpy, MatchesTheKnownOpticalQuaternion) {
  const auto q = quaternionFromRpy(-M_PI / 2, 0.0, -M_PI / 2);
  EXPECT_NEAR(q[0], -0.5, 1e-12);
  EXPECT_NEAR(q[1], 0.5, 1e-12);
  EXPECT_NEAR(q[2], -0.5, 1e-12);
  EXPECT_NEAR(q[3], 0.5, 1e-12);
  expectNear(rotate(quaternionFromRpy(0, 0, M_PI / 2), {1, 0, 0}), {0, 1, 0});
}

TEST(CameraTfLayout, UsesTheCameraNameAsPrefix) {
  for (const auto& t : cameraTfLayout("kinect")) EXPECT_EQ(t.child.rfind("kinect_", 0), 0u) << t.child;
}

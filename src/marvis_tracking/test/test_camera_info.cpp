// The one conversion from camera_info to the one camera model (marvis_msgs/camera_info.h):
// the rectified images' camera is P's pinhole at the camera_info's size, K's when P is empty;
// rectifiedCameraInfo describes those images (no distortion, R the identity, K = P).
#include <marvis_msgs/camera_info.h>

#include <gtest/gtest.h>

namespace {

sensor_msgs::CameraInfo distortedKinect() {
  sensor_msgs::CameraInfo info;
  info.width = 640;
  info.height = 480;
  info.distortion_model = "plumb_bob";
  info.D = {0.2, -0.5, 0.001, -0.002, 0.3};
  info.K = {520, 0, 318, 0, 521, 242, 0, 0, 1};
  info.R = {0.999, 0.01, 0, -0.01, 0.999, 0, 0, 0, 1};
  info.P = {500, 0, 316, 0, 0, 502, 240, 0, 0, 0, 1, 0};
  return info;
}

}  // namespace

TEST(CameraInfo, TheRectifiedCameraIsPsPinholeAtTheImageSize) {
  const marvis::PinholeCamera c = marvis_msgs::rectifiedCamera(distortedKinect());
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_DOUBLE_EQ(c.fx, 500);
  EXPECT_DOUBLE_EQ(c.fy, 502);
  EXPECT_DOUBLE_EQ(c.cx, 316);
  EXPECT_DOUBLE_EQ(c.cy, 240);
  EXPECT_TRUE(c.valid());
  // The float camera of the tracker's kernels is the same one.
  const marvis::PinholeCameraf f = c.cast<float>();
  EXPECT_EQ(f.width, 640);
  EXPECT_FLOAT_EQ(f.fx, 500.f);
  EXPECT_FLOAT_EQ(f.cy, 240.f);
}

TEST(CameraInfo, KServesWhenPIsEmpty) {
  sensor_msgs::CameraInfo info = distortedKinect();
  info.P = {};
  const marvis::PinholeCamera c = marvis_msgs::rectifiedCamera(info);
  EXPECT_DOUBLE_EQ(c.fx, 520);
  EXPECT_DOUBLE_EQ(c.fy, 521);
  EXPECT_DOUBLE_EQ(c.cx, 318);
  EXPECT_DOUBLE_EQ(c.cy, 242);
  EXPECT_FALSE(marvis_msgs::rectifiedCamera(sensor_msgs::CameraInfo()).valid());  // no focal length
}

TEST(CameraInfo, TheRectifiedCameraInfoHasNoDistortion) {
  const sensor_msgs::CameraInfo out = marvis_msgs::rectifiedCameraInfo(distortedKinect());
  for (double d : out.D) EXPECT_EQ(d, 0.0);
  EXPECT_EQ(out.D.size(), 5u);
  EXPECT_DOUBLE_EQ(out.K[0], 500);
  EXPECT_DOUBLE_EQ(out.K[2], 316);
  EXPECT_DOUBLE_EQ(out.R[0], 1);
  EXPECT_DOUBLE_EQ(out.R[1], 0);
  EXPECT_TRUE(marvis_msgs::rectifiedCamera(out) == marvis_msgs::rectifiedCamera(distortedKinect()));
}

TEST(PinholeCamera, PyramidLevelsKeepPixelCentres) {
  const marvis::PinholeCamera c{640, 480, 525, 525, 319.5, 239.5};
  const marvis::PinholeCamera l1 = c.level(1), l2 = c.level(2);
  EXPECT_EQ(l1.width, 320);
  EXPECT_EQ(l2.height, 120);
  EXPECT_DOUBLE_EQ(l1.fx, 262.5);
  // The image centre stays the image centre: (319.5 + 0.5) / 2 - 0.5 = 159.5.
  EXPECT_DOUBLE_EQ(l1.cx, 159.5);
  EXPECT_DOUBLE_EQ(l2.cy, 59.5);
  EXPECT_TRUE(c.level(0) == c);
}

// marvis_msgs/SphericalHarmonics <-> the lighting library's coefficients and dominant light
// (marvis_lighting/sh_conversions.h): a round trip keeps every value (to float), the header
// and the stale flag; a message without a dominant direction lights from +z; a direction is
// normalised and a value that is not finite refused (found by fuzz_sh_msg).
#include "marvis_lighting/sh_conversions.h"

#include <gtest/gtest.h>

using namespace marvis_lighting;

TEST(ShConversions, RoundTripKeepsEveryValue) {
  ShCoefficients sh;
  for (int i = 0; i < kShCount; ++i) sh.rgb[i] = Eigen::Vector3d(0.1 * i, -0.2 * i, 0.05 + i);
  DominantLight light;
  light.direction = Eigen::Vector3d(0.6, -0.8, 0.0);
  light.colour = Eigen::Vector3d(1.5, 1.25, 0.75);
  std_msgs::Header header;
  header.stamp = ros::Time(12, 34);
  header.frame_id = "camera_rgb_optical_frame";
  const marvis_msgs::SphericalHarmonics m = shToMsg(sh, light, header, true);
  EXPECT_EQ(m.header.frame_id, "camera_rgb_optical_frame");
  EXPECT_EQ(m.header.stamp, ros::Time(12, 34));
  EXPECT_TRUE(m.stale);
  EXPECT_FLOAT_EQ(m.dominant_color.a, 1.0f);
  const ShEstimate back = shFromMsg(m);
  for (int i = 0; i < kShCount; ++i)
    for (int c = 0; c < 3; ++c) EXPECT_FLOAT_EQ(float(back.sh.rgb[i][c]), float(sh.rgb[i][c])) << i << " " << c;
  EXPECT_NEAR((back.dominant.direction - light.direction).norm(), 0.0, 1e-12);
  EXPECT_NEAR((back.dominant.colour - light.colour).norm(), 0.0, 1e-6);
}

TEST(ShConversions, NoDominantDirectionLightsFromTheCamera) {
  marvis_msgs::SphericalHarmonics m;  // all zero
  const ShEstimate e = shFromMsg(m);
  EXPECT_EQ(e.dominant.direction, Eigen::Vector3d::UnitZ());
}

TEST(ShConversions, DirectionIsNormalisedAndNonFiniteValuesAreRefused) {
  marvis_msgs::SphericalHarmonics m;
  m.dominant_direction.x = 3, m.dominant_direction.z = 4;
  EXPECT_NEAR((shFromMsg(m).dominant.direction - Eigen::Vector3d(0.6, 0, 0.8)).norm(), 0.0, 1e-12);
  m.dominant_direction.x = 1e-300, m.dominant_direction.z = 0;  // its norm underflows
  EXPECT_EQ(shFromMsg(m).dominant.direction, Eigen::Vector3d::UnitZ());
  marvis_msgs::SphericalHarmonics nan_sh;
  nan_sh.green[4] = std::nanf("");
  EXPECT_THROW(shFromMsg(nan_sh), std::invalid_argument);
  marvis_msgs::SphericalHarmonics inf_light;
  inf_light.dominant_direction.y = INFINITY;
  EXPECT_THROW(shFromMsg(inf_light), std::invalid_argument);
}

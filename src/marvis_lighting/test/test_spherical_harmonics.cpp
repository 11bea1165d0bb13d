#include "marvis_lighting/environment_map.hpp"
#include "marvis_lighting/mirror_ball.hpp"
#include "marvis_lighting/spherical_harmonics.hpp"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>

using namespace marvis_lighting;

namespace {
EnvironmentMap constantEnvironment(float value, int w = 64) {
  EnvironmentMap env;
  env.radiance = cv::Mat(w / 2, w, CV_32FC3, cv::Scalar::all(value));
  return env;
}
}  // namespace

TEST(SphericalHarmonics, BasisIsOrthonormal) {
  // Numerical integral over the sphere with exact lat-long solid angles.
  const int w = 256, h = 128;
  double gram[kShCount][kShCount] = {};
  for (int y = 0; y < h; ++y) {
    const double d_omega = (2 * M_PI / w) * (std::cos(M_PI * y / h) - std::cos(M_PI * (y + 1) / h));
    for (int x = 0; x < w; ++x) {
      const auto b = shBasis(latLongDirection((x + 0.5) / w, (y + 0.5) / h));
      for (int i = 0; i < kShCount; ++i)
        for (int j = 0; j < kShCount; ++j) gram[i][j] += b[i] * b[j] * d_omega;
    }
  }
  for (int i = 0; i < kShCount; ++i)
    for (int j = 0; j < kShCount; ++j) EXPECT_NEAR(gram[i][j], i == j ? 1.0 : 0.0, 2e-3) << i << "," << j;
}

TEST(SphericalHarmonics, ConstantEnvironmentGivesOnlyTheDcTerm) {
  const ShCoefficients sh = projectToSh(constantEnvironment(2.0f));
  EXPECT_NEAR(sh.rgb[0].x(), 2.0 * std::sqrt(4 * M_PI), 1e-4);
  for (int i = 1; i < kShCount; ++i) EXPECT_NEAR(sh.rgb[i].norm(), 0.0, 1e-9) << i;
  // A white Lambertian surface under uniform radiance L receives E = pi L from every side.
  for (const Eigen::Vector3d n : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.6, -0.8, 0)})
    EXPECT_NEAR(irradiance(sh, n).y(), M_PI * 2.0, 2e-3);
}

TEST(SphericalHarmonics, RotationMatchesTheRotatedFunction) {
  ShCoefficients sh;
  for (int i = 0; i < kShCount; ++i) sh.rgb[i] = Eigen::Vector3d(0.1 * i + 0.3, -0.2 * i, 0.05 * i * i);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const ShCoefficients rot = rotated(sh, R);
  auto radiance = [](const ShCoefficients& c, const Eigen::Vector3d& d) {
    const auto y = shBasis(d);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int i = 0; i < kShCount; ++i) sum += y[i] * c.rgb[i];
    return sum;
  };
  for (const Eigen::Vector3d d : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.48, 0.6, 0.64)})
    EXPECT_LT((radiance(rot, d) - radiance(sh, R * d)).norm(), 1e-9);
}

TEST(EnvironmentMap, LatLongRoundTripAndRealProbe) {
  for (double u : {0.1, 0.5, 0.8})
    for (double v : {0.2, 0.5, 0.9}) {
      double u2, v2;
      latLongCoordinates(latLongDirection(u, v), u2, v2);
      EXPECT_NEAR(u, u2, 1e-12);
      EXPECT_NEAR(v, v2, 1e-12);
    }
  const EnvironmentMap grace = loadEnvironmentMap(std::string(MARVIS_SHARED_DATA) + "/probes/grace.hdr");
  EXPECT_EQ(grace.radiance.cols, 2 * grace.radiance.rows);
  EXPECT_GT(grace.meanLuminance(), 0.0);
  EXPECT_THROW(loadEnvironmentMap("/nonexistent.hdr"), std::runtime_error);
}

// A header that claims a huge map is refused before OpenCV allocates it, and a file that is not
// a Radiance HDR is refused without trying every codec (found by fuzz_environment_map).
TEST(EnvironmentMap, HugeClaimsAndOtherFormatsAreRefused) {
  const auto refusal = [](const std::string& bytes) {
    const std::string path = ::testing::TempDir() + "/marvis_env.hdr";
    std::ofstream(path, std::ios::binary) << bytes;
    try {
      loadEnvironmentMap(path);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("loaded");
  };
  EXPECT_NE(refusal("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 20000 +X 40000\n").find("claims 40000 x 20000"),
            std::string::npos);
  EXPECT_NE(refusal("\x89PNG\r\n\x1a\n").find("not a Radiance HDR file"), std::string::npos);
  EXPECT_NE(refusal("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n").find("no resolution line"), std::string::npos);
}

TEST(MirrorBall, ReflectionMappingIsExact) {
  // The ball's centre reflects the camera's own direction, its rim what lies behind it.
  EXPECT_TRUE(mirrorBallDirection(0, 0).isApprox(Eigen::Vector3d(0, 0, -1)));
  EXPECT_NEAR(mirrorBallDirection(1, 0).z(), 1.0, 1e-12);
  // Half way (r = sin 45 deg) the reflection is perpendicular to the view ray.
  EXPECT_NEAR(mirrorBallDirection(std::sqrt(0.5), 0).z(), 0.0, 1e-12);
  // A constant environment gives a uniform ball; exposure and gamma map it to 8 bits.
  MirrorBallView view;
  view.image_size = cv::Size(64, 64);
  view.centre = {32, 32};
  view.radius_px = 20;
  const cv::Mat ldr = toLdr8(renderMirrorBall(constantEnvironment(0.5f), view), 1.0, 2.2);
  EXPECT_EQ(ldr.at<cv::Vec3b>(32, 32)[1], std::lround(255 * std::pow(0.5, 1 / 2.2)));
  EXPECT_EQ(ldr.at<cv::Vec3b>(2, 2)[1], 0);
}

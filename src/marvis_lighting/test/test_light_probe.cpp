#include "marvis_lighting/environment_map.hpp"
#include "marvis_lighting/light_probe.hpp"
#include "marvis_lighting/mirror_ball.hpp"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>

using namespace marvis_lighting;

namespace {
double totalSolidAngle(ProbeMapping m, int w) {
  double sum = 0;
  for (int y = 0; y < w; ++y)
    for (int x = 0; x < w; ++x) sum += pixelSolidAngle(m, w, x, y);
  return sum;
}

// The w x w bounding square of a ball rendered at its centre, linear RGB.
cv::Mat renderCrop(const EnvironmentMap& env, int w, const Eigen::Matrix3d& R_env_camera) {
  return renderMirrorBall(env, cropView(w, R_env_camera));
}
}  // namespace

TEST(LightProbe, SolidAnglesCoverTheSphere) {
  for (ProbeMapping m : {ProbeMapping::kMirrorBall, ProbeMapping::kAngularMap})
    EXPECT_NEAR(totalSolidAngle(m, 128), 4 * M_PI, 2e-3) << int(m);
  // The seed's sinc formula is the angular map's exact solid angle inside the disc ...
  EXPECT_NEAR(seedSincSolidAngle(128, 80, 70) / pixelSolidAngle(ProbeMapping::kAngularMap, 128, 80, 70), 1.0, 1e-3);
  // ... but not a mirror ball's, which is 16 / w^2 for every interior pixel.
  EXPECT_NEAR(pixelSolidAngle(ProbeMapping::kMirrorBall, 128, 80, 70), 16.0 / (128 * 128), 1e-12);
  EXPECT_GT(std::abs(seedSincSolidAngle(128, 120, 64) / pixelSolidAngle(ProbeMapping::kMirrorBall, 128, 120, 64) - 1),
            0.5);
}

TEST(LightProbe, MappingsAgreeAtTheCentreAndDifferElsewhere) {
  Eigen::Vector3d a, b;
  ASSERT_TRUE(probeDirection(ProbeMapping::kMirrorBall, 0, 0, a));
  ASSERT_TRUE(probeDirection(ProbeMapping::kAngularMap, 0, 0, b));
  EXPECT_TRUE(a.isApprox(b));
  // Half way out: the mirror ball already reflects 60 deg off the view axis, the angular map 90.
  ASSERT_TRUE(probeDirection(ProbeMapping::kMirrorBall, 0.5, 0, a));
  ASSERT_TRUE(probeDirection(ProbeMapping::kAngularMap, 0.5, 0, b));
  EXPECT_NEAR(std::acos(-a.z()) * 180 / M_PI, 60.0, 1e-9);
  EXPECT_NEAR(std::acos(-b.z()) * 180 / M_PI, 90.0, 1e-9);
  EXPECT_FALSE(probeDirection(ProbeMapping::kMirrorBall, 0.8, 0.8, a));
}

TEST(LightProbe, MappingsRoundTrip) {
  for (ProbeMapping m : {ProbeMapping::kMirrorBall, ProbeMapping::kAngularMap})
    for (double a : {-0.9, -0.3, 0.0, 0.45, 0.7})
      for (double b : {-0.6, 0.1, 0.5}) {
        if (a * a + b * b > 0.98) continue;
        Eigen::Vector3d d;
        ASSERT_TRUE(probeDirection(m, a, b, d));
        EXPECT_NEAR(d.norm(), 1.0, 1e-12);
        double a2, b2;
        probeCoordinates(m, d, a2, b2);
        EXPECT_NEAR(a2, a, 1e-9) << int(m);
        EXPECT_NEAR(b2, b, 1e-9) << int(m);
      }
}

TEST(LightProbe, ConstantEnvironmentGivesOnlyTheDcTerm) {
  EnvironmentMap env;
  env.radiance = cv::Mat(64, 128, CV_32FC3, cv::Scalar::all(0.5));
  const ProbeTable table = makeProbeTable(128);
  const ShCoefficients sh = estimateShLinear(renderCrop(env, 128, Eigen::Matrix3d::Identity()), table);
  EXPECT_NEAR(sh.rgb[0].x(), 0.5 * std::sqrt(4 * M_PI), 2e-3);
  for (int i = 1; i < kShCount; ++i) EXPECT_LT(sh.rgb[i].norm(), 2e-3) << i;
  // 8-bit path: 0.5 linear encodes to 186 and decodes back within a quantum.
  cv::Mat ldr = toLdr8(renderCrop(env, 128, Eigen::Matrix3d::Identity()), 1.0);
  const ShCoefficients sh8 = estimateSh(ldr, table, Linearisation::inverseGamma(2.2));
  EXPECT_NEAR(sh8.rgb[0].y() / sh.rgb[0].y(), 1.0, 0.01);
  EXPECT_THROW(estimateSh(cv::Mat(64, 64, CV_8UC3), table, Linearisation::inverseGamma()), std::invalid_argument);
}

TEST(LightProbe, DirectionalLightGivesTheRightDominantDirection) {
  // A small bright patch around +x +z (world), nothing else.
  EnvironmentMap env;
  env.radiance = cv::Mat(128, 256, CV_32FC3, cv::Scalar::all(0.0));
  const Eigen::Vector3d light = Eigen::Vector3d(1, 0.3, 1).normalized();
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 256; ++x)
      if (latLongDirection((x + 0.5) / 256, (y + 0.5) / 128).dot(light) > std::cos(0.1))
        env.radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(100, 80, 60);
  const ShCoefficients truth = projectToSh(env);
  const DominantLight d = dominantLight(truth);
  EXPECT_GT(d.direction.dot(light), std::cos(2 * M_PI / 180));
  EXPECT_GT(d.colour.x(), d.colour.z());
  // Band 0..2 of a (nearly) directional light: Y_i(l) times its power, for every i.
  const auto y = shBasis(light);
  for (int i = 1; i < kShCount; ++i) EXPECT_NEAR(truth.rgb[i].x() / truth.rgb[0].x(), y[i] / y[0], 0.02) << i;
  // Shading: a surface facing the light is brighter than one facing away.
  const Eigen::Vector3d albedo(0.5, 0.5, 0.5);
  EXPECT_GT(shade(truth, d, albedo, light, light).x(), shade(truth, d, albedo, -light, light).x());
}

TEST(LightProbe, EstimatesFromRealProbesMatchTheTruthAtW128) {
  const Eigen::Matrix3d R_env_camera =
      Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
      (Eigen::Matrix3d() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished();  // optical -> body, turned
  const ProbeTable table = makeProbeTable(128);
  for (const std::string name : {"grace", "uffizi", "pisa"}) {
    const EnvironmentMap env = loadEnvironmentMap(std::string(MARVIS_SHARED_DATA) + "/probes/" + name + ".hdr");
    // Truth in the probe camera's frame: sh_cam(d) = sh_world(R_env_camera d).
    const ShCoefficients truth = rotated(projectToSh(env), R_env_camera);
    const ShCoefficients est = estimateShLinear(renderCrop(env, 128, R_env_camera), table);
    EXPECT_GE(averageRelativeAccuracy(est, truth), 0.99) << name;
    EXPECT_NEAR(est.rgb[0].x() / truth.rgb[0].x(), 1.0, 0.005) << name;
    // The same through 8 bits without clipping (exposure so that the brightest pixel is 1).
    const cv::Mat linear = renderCrop(env, 128, R_env_camera);
    double peak;
    cv::minMaxLoc(linear.reshape(1), nullptr, &peak);
    ShCoefficients est8 = estimateSh(toLdr8(linear, 1.0 / peak), table, Linearisation::inverseGamma(2.2));
    for (auto& c : est8.rgb) c *= peak;
    EXPECT_NEAR(est8.rgb[0].x() / truth.rgb[0].x(), 1.0, 0.05) << name;
  }
}

#include "marvis_lighting/ball_detector.hpp"

TEST(BallDetector, FindsTheBallInADerivedWebcamImage) {
  const EnvironmentMap pisa = loadEnvironmentMap(std::string(MARVIS_SHARED_DATA) + "/probes/pisa.hdr");
  MirrorBallView view;
  view.centre = Eigen::Vector2d(351.3, 228.6);
  view.radius_px = 141.7;
  const cv::Mat ldr = toLdr8(renderMirrorBall(pisa, view), 0.18 / pisa.meanLuminance(), 2.2, 0.004, 3);
  BallDetector detector;
  const auto ball = detector.detect(ldr);
  ASSERT_TRUE(ball.has_value());
  EXPECT_NEAR(ball->x, 351.3, 1.0);
  EXPECT_NEAR(ball->y, 228.6, 1.0);
  EXPECT_NEAR(ball->radius, 141.7, 1.5);
  // Tracked: the second frame searches near the first ball and finds it again.
  const auto again = detector.detect(ldr);
  ASSERT_TRUE(again.has_value());
  EXPECT_NEAR(again->x, ball->x, 0.5);
  // Nothing to find in a flat image; bad input is refused clearly.
  BallDetector fresh;
  EXPECT_FALSE(fresh.detect(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(40))).has_value());
  EXPECT_THROW(fresh.detect(cv::Mat(10, 10, CV_16UC1)), std::invalid_argument);
}

TEST(BallDetector, OutlineIsTheOuterStepWhereTheRimIsFaint) {
  // A ball whose rim, on its lower half, reflects something barely brighter than the wall for
  // its outermost 1.5 px, with a bright reflection inside: two steps, the outer one the edge. On
  // its upper half a clean edge. 8-bit gamma 2.2, each pixel the mean of 16 x 16 samples.
  const double cx = 100.3, cy = 90.6, radius = 60.0;
  auto linear = [&](double x, double y) {
    const double r = std::hypot(x - cx, y - cy);
    if (r > radius) return 0.018;                  // the wall
    if (y > cy && r > radius - 1.5) return 0.045;  // the faint rim
    return 0.8;
  };
  cv::Mat image(180, 200, CV_8UC3);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      double sum = 0;
      for (int j = 0; j < 16; ++j)
        for (int i = 0; i < 16; ++i) sum += linear(x - 0.5 + (i + 0.5) / 16, y - 0.5 + (j + 0.5) / 16);
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b::all(cv::saturate_cast<uchar>(std::lround(255 * std::pow(sum / 256, 1 / 2.2))));
    }
  const Circle found = fitOutline(image, Circle{cx + 1, cy - 1, radius - 2});
  EXPECT_NEAR(found.x, cx, 0.15);
  EXPECT_NEAR(found.y, cy, 0.15);
  EXPECT_NEAR(found.radius, radius, 0.15);
}

TEST(BallDetector, CropFeedsTheTablesTheRightPixels) {
  // Crop of a rendered ball at the exact circle equals rendering the crop directly.
  const EnvironmentMap wells = loadEnvironmentMap(std::string(MARVIS_SHARED_DATA) + "/probes/wells.hdr");
  MirrorBallView view;
  view.centre = Eigen::Vector2d(320, 240);
  view.radius_px = 150;
  const cv::Mat image = renderMirrorBall(wells, view);
  const cv::Mat crop = cropBall(image, Circle{320, 240, 150}, 128);
  const ShCoefficients a = estimateShLinear(crop, makeProbeTable(128));
  const ShCoefficients b = estimateShLinear(renderCrop(wells, 128, view.R_env_camera), makeProbeTable(128));
  EXPECT_GT(averageRelativeAccuracy(a, b), 0.98);
}

#include "marvis_lighting/perspective_probe.hpp"

TEST(PerspectiveProbe, ConeRoundTripsAndTableCoversTheSphere) {
  const PinholeCamera K{640, 480, 500, 500, 319.5, 239.5};
  const BallCone cone{Eigen::Vector3d(0.05, -0.03, 1).normalized(), 0.11};
  const Circle seen = circleOfCone(K, cone);
  const BallCone back = coneOfCircle(K, seen);
  EXPECT_LT((back.axis - cone.axis).norm(), 1e-9);
  EXPECT_NEAR(back.sin_alpha, cone.sin_alpha, 1e-9);
  // The head-on centre reflects the camera; basis x solid angle sums to the sphere (the
  // blind cone behind the ball included).
  Eigen::Vector3d d;
  ASSERT_TRUE(reflectedOnCone(cone, cone.axis, d));
  EXPECT_LT((d + cone.axis).norm(), 1e-12);
  const ProbeTable t = makePerspectiveProbeTable(64, K, seen);
  double y00 = 0;
  for (std::size_t n = 0; n < t.pixels.size(); ++n) y00 += t.weight[n][0] * t.coverage[n];
  EXPECT_NEAR(y00 / kSh0, 4 * M_PI, 2e-3);
}

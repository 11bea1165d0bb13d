// The independent probe renderer (src/tools/probe_raytracer) and the estimator scored on it.
#include "marvis_lighting/environment_map.hpp"
#include "marvis_lighting/probe_estimator.hpp"
#include "probe_raytracer.hpp"
#include "reference_sh.hpp"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>

using namespace marvis_lighting;

namespace {

const Eigen::Vector3d kWhite(1, 1, 1);

// A 640x480 camera (f = 500 px) 0.45 m from a 5 cm ball a little off its axis: r = 56 px.
probe_rt::ProbeScene smallScene() {
  probe_rt::ProbeScene scene;
  scene.camera = marvis::PinholeCamera{640, 480, 500, 500, 319.5, 239.5};
  scene.ball_centre = Eigen::Vector3d(0.02, -0.01, 0.45);
  scene.samples = 3;
  scene.wall = Eigen::Vector3d::Constant(0.05);
  return scene;
}

// The seed's ARA on grey coefficients, a zero truth scored against |L_00|.
double ara(const ShCoefficients& est, const probe_rt::Sh9& truth) {
  const Eigen::Vector3d lum(0.2126, 0.7152, 0.0722);
  double sum = 0;
  for (int i = 0; i < kShCount; ++i) {
    const double e = lum.dot(est.rgb[i]), t = lum.dot(truth[i]);
    sum += 1.0 - std::abs(e - t) / (t != 0 ? std::abs(t) : std::abs(lum.dot(truth[0])));
  }
  return sum / kShCount;
}

struct Scored {
  double perspective = 0, orthographic = 0;
};

// Ray-traces the environment (a function of camera-frame directions), finds and crops the
// ball as the nodelet does, and scores the estimate with and without the intrinsics.
Scored scoreOnRayTracedProbe(const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& radiance,
                             const probe_rt::Sh9& truth, int w = 64) {
  const probe_rt::ProbeScene scene = smallScene();
  const probe_rt::LatLongMap env = probe_rt::tabulate(512, radiance);  // R_env_camera = I
  const cv::Mat linear = probe_rt::renderProbe(env, scene);
  ProbeEstimatorParams params;
  params.w = w;
  params.camera = scene.camera;
  ProbeEstimator estimator(params);
  std::string why;
  const auto est = estimator.update(probe_rt::toWebcam8(linear, 0.5), why);
  EXPECT_TRUE(est.has_value()) << why;
  if (!est) return {};
  const cv::Mat crop = cropBall(linear, est->ball, w);
  return {ara(estimateShLinear(crop, estimator.tableFor(est->ball)), truth),
          ara(estimateShLinear(crop, makeProbeTable(w)), truth)};
}

}  // namespace

TEST(ProbeRaytracer, LatLongConventionIsTheEnvironmentMaps) {
  // Written apart from environment_map.cpp; both must agree on the recordings' world frame.
  for (double u : {0.0, 0.13, 0.5, 0.75, 0.9})
    for (double v : {0.05, 0.3, 0.5, 0.81}) {
      const Eigen::Vector3d d = probe_rt::directionAt(u, v);
      EXPECT_LT((d - latLongDirection(u, v)).norm(), 1e-12) << u << " " << v;
      double u2, v2;
      probe_rt::coordinatesOf(d, u2, v2);
      EXPECT_NEAR(std::fmod(u2 + 1.0, 1.0), std::fmod(u + 1.0, 1.0), 1e-12);
      EXPECT_NEAR(v2, v, 1e-12);
    }
  EXPECT_LT((probe_rt::directionAt(0.5, 0.5) - Eigen::Vector3d::UnitX()).norm(), 1e-12);  // centre: +x
  EXPECT_LT((probe_rt::directionAt(0.2, 0.0) - Eigen::Vector3d::UnitZ()).norm(), 1e-12);  // top row: up
}

TEST(ProbeRaytracer, ConstantEnvironmentGivesAUniformBall) {
  probe_rt::ProbeScene scene = smallScene();
  const probe_rt::LatLongMap env =
      probe_rt::tabulate(64, [](const Eigen::Vector3d&) { return Eigen::Vector3d(0.7, 0.5, 0.3); });
  const cv::Mat image = probe_rt::renderProbe(env, scene);
  const Eigen::Vector3d s = probe_rt::silhouette(scene);
  int on_ball = 0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const double r = std::hypot(x - s.x(), y - s.y());
      const cv::Vec3f p = image.at<cv::Vec3f>(y, x);
      if (r < s.z() - 2) {
        ASSERT_NEAR(p[0], 0.7, 1e-5);
        ASSERT_NEAR(p[2], 0.3, 1e-5);
        ++on_ball;
      } else if (r > s.z() + 3) {
        ASSERT_NEAR(p[1], 0.05, 1e-6);  // the wall
      }
    }
  EXPECT_GT(on_ball, 0.9 * M_PI * (s.z() - 2) * (s.z() - 2));
}

TEST(ProbeRaytracer, BallSeenHeadOnReflectsTheCameraAtItsCentre) {
  probe_rt::ProbeScene scene;
  scene.ball_centre = Eigen::Vector3d(0, 0, 0.5);
  Eigen::Vector3d r;
  ASSERT_TRUE(probe_rt::reflectedDirection(scene, Eigen::Vector3d::UnitZ(), r));
  EXPECT_LT((r - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);
  // Half way to the rim (in sin of the incidence angle) the reflection turns 60 deg, less the
  // ray's own tilt: perspective, not the orthographic 2 asin(rho).
  const double sin_alpha = 0.05 / 0.5, beta = std::asin(0.5 * sin_alpha);
  ASSERT_TRUE(probe_rt::reflectedDirection(scene, Eigen::Vector3d(std::sin(beta), 0, std::cos(beta)), r));
  EXPECT_NEAR(std::acos(-r.z()), M_PI / 3 - beta, 1e-9);
  EXPECT_FALSE(probe_rt::reflectedDirection(scene, Eigen::Vector3d(0.2, 0, 1).normalized(), r));
}

TEST(ProbeRaytracer, CapClosedFormMatchesItsProjection) {
  const Eigen::Vector3d s = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const double radius = 0.2;
  const probe_rt::LatLongMap env = probe_rt::tabulate(
      512, [&](const Eigen::Vector3d& d) { return d.dot(s) > std::cos(radius) ? kWhite : Eigen::Vector3d::Zero(); });
  const probe_rt::Sh9 numeric = probe_rt::project(env, Eigen::Matrix3d::Identity(), 2);
  const probe_rt::Sh9 closed = probe_rt::capSh(s, radius, kWhite);
  for (int i = 0; i < kShCount; ++i) EXPECT_NEAR(numeric[i].x(), closed[i].x(), 2e-3 * closed[0].x()) << i;
}

TEST(ProbeRaytracer, EstimatorRecoversAConstantEnvironment) {
  const Scored s = scoreOnRayTracedProbe([](const Eigen::Vector3d&) { return kWhite; }, probe_rt::constantSh(kWhite));
  EXPECT_GT(s.perspective, 0.995);
}

TEST(ProbeRaytracer, EstimatorRecoversADirectionalLight) {
  // A 10 deg light towards the camera's upper left over a dim ambient: an orthographic
  // mapping (or any wrong one) misplaces it and fails by far.
  const Eigen::Vector3d s = Eigen::Vector3d(-0.5, -0.6, -0.62).normalized();
  const double radius = 10 * M_PI / 180, ambient = 0.2, power = 20;
  probe_rt::Sh9 truth = probe_rt::capSh(s, radius, power * kWhite);
  truth[0] += probe_rt::constantSh(ambient * kWhite)[0];
  const Scored score = scoreOnRayTracedProbe(
      [&](const Eigen::Vector3d& d) { return (ambient + (d.dot(s) > std::cos(radius) ? power : 0.0)) * kWhite; },
      truth);
  EXPECT_GT(score.perspective, 0.98);
  EXPECT_LT(score.orthographic, 0.95);
}

TEST(ProbeRaytracer, DetectorFindsTheOutlineToATenthOfAPixel) {
  // A bright ball on a dim wall, 8 bits, gamma 2.2: the outline at half coverage, not where
  // the gamma-encoded step is half way (a third of a pixel out).
  const probe_rt::ProbeScene scene = smallScene();
  const probe_rt::LatLongMap env = probe_rt::tabulate(64, [](const Eigen::Vector3d&) { return kWhite; });
  const cv::Mat ldr = probe_rt::toWebcam8(probe_rt::renderProbe(env, scene), 0.5);
  BallDetector detector;
  const auto ball = detector.detect(ldr);
  ASSERT_TRUE(ball.has_value());
  const Eigen::Vector3d truth = probe_rt::silhouette(scene);
  EXPECT_NEAR(ball->x, truth.x(), 0.1);
  EXPECT_NEAR(ball->y, truth.y(), 0.1);
  EXPECT_NEAR(ball->radius, truth.z(), 0.1);
}

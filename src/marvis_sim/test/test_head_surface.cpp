#include "marvis_render/volume_io.hpp"
#include "marvis_sim/head_model.hpp"
#include "marvis_sim/motion.hpp"
#include "marvis_sim/scene.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace marvis_sim;

namespace {
// A sphere of radius R (mm) as a volume whose values are R^2 - |p - c|^2 (inside > 0).
marvis_render::Volume sphereVolume(double R, double spacing, int n) {
  marvis_render::Volume v;
  v.size = Eigen::Vector3i(n, n, n);
  v.spacing = Eigen::Vector3d::Constant(spacing);
  v.data.resize(v.voxelCount());
  const Eigen::Vector3d c = Eigen::Vector3d::Constant((n - 1) * spacing / 2);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) v.at(i, j, k) = float(R * R - (Eigen::Vector3d(i, j, k) * spacing - c).squaredNorm());
  return v;
}

SceneLighting uniformLighting() {
  SceneLighting l;
  l.environment.radiance = cv::Mat(32, 64, CV_32FC3, cv::Scalar::all(1.0));
  l.sh_world = marvis_lighting::projectToSh(l.environment);
  l.colour_noise = 0;
  return l;
}
}  // namespace

TEST(HeadSurface, RayCastDepthOfASphereMatchesTheAnalyticValue) {
  const double R = 80.0, h = 2.0;  // mm
  HeadModel sphere(sphereVolume(R, h, 96), 0.0f, HeadAnatomy{});
  // The head frame is centred on the skin box, i.e. on the sphere.
  EXPECT_NEAR(sphere.headFromVolume().translation().norm(), 0.095 * std::sqrt(3.0), 1e-9);
  const SceneLighting light = uniformLighting();
  const FaceTexture skin;
  LensCamera cam;
  SceneRenderer renderer(cam, sphere, skin, light);
  const Eigen::Isometry3d pose = neutralPose(0.6);  // sphere centre 0.6 m ahead
  const RenderedFrame f = renderer.render(pose, nullptr, 1);
  // Trilinear interpolation of a quadratic errs by at most 3 h^2 / 4 in value, i.e. by
  // 3 h^2 / (8 R) in radius: 0.019 mm here.
  const double tol_m = 3 * h * h / (8 * R) / 1000.0 + 1e-7;
  int checked = 0;
  for (int v = 0; v < cam.height; v += 5)
    for (int u = 0; u < cam.width; u += 5) {
      const Eigen::Vector3d d = cam.ray(u, v);
      // Distance of the ray from the sphere's centre c = (0, 0, 0.6).
      const double perp = 0.6 * std::sqrt(1.0 - d.z() * d.z() / d.squaredNorm()), r = R / 1000.0;
      if (perp > r + tol_m) {
        EXPECT_NE(f.label.at<uint8_t>(v, u), 1) << u << "," << v;
        continue;
      }
      if (perp > 0.9 * r) continue;  // grazing: hit or miss both allowed
      ASSERT_EQ(f.label.at<uint8_t>(v, u), 1) << u << "," << v;
      // Analytic: |t d - c|^2 = r^2, nearest root; depth = t since d.z = 1.
      const double a = d.squaredNorm(), b = -2 * 0.6 * d.z(), c = 0.36 - r * r;
      const double t = (-b - std::sqrt(b * b - 4 * a * c)) / (2 * a);
      const double cos_incidence = std::sqrt(1.0 - (perp / r) * (perp / r));
      EXPECT_NEAR(f.depth_m.at<float>(v, u), t, tol_m / cos_incidence + 2e-7) << u << "," << v;
      ++checked;
    }
  EXPECT_GT(checked, 400);
  // The centre pixel looks straight at the sphere: incidence cosine 1.
  EXPECT_NEAR(f.cos_incidence.at<float>(240, 320), 1.0, 1e-3);
}

TEST(HeadSurface, RealCtHeadIsPlacedFacingTheCamera) {
  marvis_render::Volume ct =
      marvis_render::readVolume(std::string(MARVIS_SHARED_DATA) + "/volumes/headsq_64x64x93_u16le.mhd");
  HeadModel head(std::move(ct), 500.0f, HeadAnatomy{"-y", "-z"});
  const Eigen::Vector3d size = head.skinBounds().sizes();
  // A head: 12-25 cm in each direction.
  for (int a = 0; a < 3; ++a) {
    EXPECT_GT(size(a), 0.12) << a;
    EXPECT_LT(size(a), 0.25) << a;
  }
  // The nose is the front-most point: ahead of the centre, near the mid-plane.
  const Eigen::Vector3d nose = head.noseTip();
  EXPECT_GT(nose.x(), 0.06);
  EXPECT_LT(std::abs(nose.y()), 0.021);
  // Seen from the neutral pose, the nose is the nearest point to the camera.
  const Eigen::Isometry3d pose = neutralPose(0.75);
  const Eigen::Vector3d nose_cam = pose * nose;
  EXPECT_NEAR(nose_cam.z(), 0.75 - nose.x(), 1e-9);
  EXPECT_LT(std::abs(faceAngleToCamera(pose)), 1e-6);
}

// A volume with a face in front passes the face check; Colin27's MNI box (ch2), which cuts
// the face off, and a head given the wrong axes do not, and say why.
TEST(HeadSurface, OnlyAVolumeWithAFaceInFrontPassesTheFaceCheck) {
  const std::string dir = std::string(MARVIS_SHARED_DATA) + "/volumes/";
  const marvis_sim::HeadModel ct(marvis_render::readVolume(dir + "headsq_64x64x93_u16le.mhd"), 500.0f, {"-y", "-z"});
  const marvis_sim::HeadModel mri(marvis_render::readVolume(dir + "chris_t1.nii.gz"), 40.0f, {"-y", "+z", 70.0});
  const marvis_sim::HeadModel faceless(marvis_render::readVolume(dir + "ch2.nii.gz"), 40.0f, {"-y", "+z"});
  const marvis_sim::HeadModel backwards(marvis_render::readVolume(dir + "headsq_64x64x93_u16le.mhd"), 500.0f,
                                        {"+y", "-z"});
  for (const auto* head : {&ct, &mri}) {
    const marvis_sim::FaceCheck c = head->checkFace();
    EXPECT_TRUE(c.ok) << c.why;
    EXPECT_GT(c.nose_prominence_mm, 15.0);
  }
  for (const auto* head : {&faceless, &backwards}) {
    const marvis_sim::FaceCheck c = head->checkFace();
    EXPECT_FALSE(c.ok) << "prominence " << c.nose_prominence_mm << " mm, below the nose " << c.below_nose_mm << " mm";
    EXPECT_FALSE(c.why.empty());
  }
}

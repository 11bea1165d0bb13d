// The realistic recordings (--realism real): body and chair, lens distortion, colour at
// another instant than depth, auto-exposure, the distance script, and the fixed depth pattern
// calibrated from the wall script.
#include "marvis_sim/recording.hpp"
#include "marvis_tracking/depth_pattern.hpp"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

using namespace marvis_sim;

namespace {
const std::string kData = MARVIS_SHARED_DATA;

RecordingConfig headsqConfig(const std::string& script, double duration = 0) {
  RecordingConfig c;
  const HeadPreset* p = findHeadPreset("headsq");
  c.volume_path = kData + "/volumes/" + p->file;
  c.iso_value = p->iso;
  c.anatomy = p->anatomy;
  c.environment_path = kData + "/probes/wells.hdr";
  c.face_photo_path = kData + "/faces/astronaut.png";
  c.motion.script = script;
  c.motion.duration_s = duration;
  c.probe_size = cv::Size(160, 120);
  c.probe_radius_px = 50;
  return c;
}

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

const std::array<double, 5> kKinectRgbLens{{0.26451622, -0.83990749, -0.0019922302, 0.0014371996, 0.91192465}};

cv::Point2d projectWithOpenCv(const LensCamera& cam, const Eigen::Vector3d& p) {
  const cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  std::vector<cv::Point2d> out;
  cv::projectPoints(std::vector<cv::Point3d>{{p.x(), p.y(), p.z()}}, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K,
                    std::vector<double>(cam.D.begin(), cam.D.end()), out);
  return out[0];
}

cv::Point2d centroid(const cv::Mat& mask) {
  const cv::Moments m = cv::moments(mask, true);
  return {m.m10 / m.m00, m.m01 / m.m00};
}

int lowestRow(const cv::Mat& mask) {
  for (int v = mask.rows - 1; v >= 0; --v)
    if (cv::countNonZero(mask.row(v))) return v;
  return -1;
}
}  // namespace

TEST(Realism, PresetsSetEverythingOrNothing) {
  RecordingConfig c;
  applyRealism("real", c);
  EXPECT_TRUE(c.realism.body);
  EXPECT_TRUE(c.realism.auto_exposure);
  EXPECT_TRUE(c.camera.distorted());
  EXPECT_TRUE(c.noise.hasFixedPattern());
  EXPECT_GT(c.realism.colour_time_offset_s, 0.0);
  EXPECT_LE(c.realism.colour_time_offset_s, 0.015);
  applyRealism("clean", c);
  const RecordingConfig plain;
  EXPECT_FALSE(c.realism.body || c.realism.auto_exposure || c.camera.distorted() || c.noise.hasFixedPattern());
  EXPECT_EQ(c.realism.colour_time_offset_s, plain.realism.colour_time_offset_s);
  EXPECT_THROW(applyRealism("gritty", c), std::invalid_argument);
}

TEST(Realism, PixelRaysProjectBackWhereOpenCvSays) {
  LensCamera cam;
  cam.D = kKinectRgbLens;
  double worst = 0;
  for (int v = 0; v < cam.height; v += 16)
    for (int u = 0; u < cam.width; u += 16) {
      const Eigen::Vector3d ray = cam.ray(u, v);
      ASSERT_TRUE(std::isfinite(ray.x())) << u << "," << v;
      const cv::Point2d p = projectWithOpenCv(cam, ray);
      worst = std::max(worst, std::hypot(p.x - u, p.y - v));
      EXPECT_LT((cam.project(ray) - Eigen::Vector2d(u, v)).norm(), 1e-6);
    }
  EXPECT_LT(worst, 1e-6);
  // The lens moves an off-axis point by pixels, not by nothing.
  LensCamera ideal;
  const Eigen::Vector3d corner_ray = ideal.ray(600, 450);
  EXPECT_GT((cam.project(corner_ray) - Eigen::Vector2d(600, 450)).norm(), 5.0);
}

TEST(Realism, DistortionMovesARenderedPointAsPlumbBobSays) {
  // A 20 mm sphere off-axis: the centroid of its image moves as cv::projectPoints moves its centre.
  HeadModel sphere(sphereVolume(20.0, 1.0, 48), 0.0f, HeadAnatomy{});
  SceneLighting light;
  light.environment.radiance = cv::Mat(32, 64, CV_32FC3, cv::Scalar::all(1.0));
  light.sh_world = marvis_lighting::projectToSh(light.environment);
  light.colour_noise = 0;
  const FaceTexture skin;
  LensCamera ideal, lens;
  lens.D = kKinectRgbLens;
  Eigen::Isometry3d pose = neutralPose(0.6);
  pose.translation() = Eigen::Vector3d(0.2, 0.14, 0.6);
  const cv::Mat seen_ideal = SceneRenderer(ideal, sphere, skin, light).render(pose, nullptr, 1).label == 1;
  const cv::Mat seen_lens = SceneRenderer(lens, sphere, skin, light).render(pose, nullptr, 1).label == 1;
  const Eigen::Vector3d c = pose.translation();
  const cv::Point2d expected = projectWithOpenCv(lens, c) - projectWithOpenCv(ideal, c);
  const cv::Point2d moved = centroid(seen_lens) - centroid(seen_ideal);
  EXPECT_GT(std::hypot(expected.x, expected.y), 4.0);
  EXPECT_NEAR(moved.x, expected.x, 0.25);
  EXPECT_NEAR(moved.y, expected.y, 0.25);
}

TEST(Realism, TheBodyStandsWithinTheDepthCutBelowTheHead) {
  RecordingConfig c = headsqConfig("still", 0.1);
  const GeneratedFrame head_only = RecordingGenerator(c).frame(0);
  c.realism.body = true;
  const GeneratedFrame with_body = RecordingGenerator(c).frame(0);
  const cv::Mat head = head_only.label == 1;
  const int below = lowestRow(head) + 1;
  ASSERT_GT(below, 0);
  ASSERT_LT(below, c.camera.height - 40);
  // Below the head, within the 1.3 m cut: nothing but noise without the body, the body with it.
  auto nearPixelsBelow = [&](const GeneratedFrame& f) {
    const cv::Mat rows = f.depth_mm.rowRange(below, f.depth_mm.rows);
    return cv::countNonZero((rows > 0) & (rows < 1300));
  };
  EXPECT_LT(nearPixelsBelow(head_only), 100);
  EXPECT_GT(nearPixelsBelow(with_body), 30000);
  EXPECT_GT(cv::countNonZero(with_body.label.rowRange(below, c.camera.height) == 3), 30000);
  EXPECT_GT(cv::countNonZero(with_body.label == 4), 2000);  // the chair back beside the torso
  // The head's label stays exact: the body only hides some of it, never adds to it.
  const cv::Mat head_with_body = with_body.label == 1;
  EXPECT_EQ(cv::countNonZero(head_with_body & ~head), 0);
  EXPECT_GT(cv::countNonZero(head_with_body), 0.95 * cv::countNonZero(head));  // the neck covers the cut chin
  // Plain clothing in colour: bluish where the torso is (well below the neck).
  const cv::Mat torso = with_body.label.rowRange(below + 80, c.camera.height) == 3;
  const cv::Scalar shirt = cv::mean(with_body.rgb.rowRange(below + 80, c.camera.height), torso);
  EXPECT_GT(shirt[2], shirt[0] + 20) << shirt;
}

TEST(Realism, TheColourIsCapturedAtItsOwnInstant) {
  // During the first burst of `fast` (t = 3.2 s) the head moves about 10 mm per frame; colour
  // captured one frame period after depth must show the next frame's pose.
  RecordingConfig c = headsqConfig("fast");
  const RecordingGenerator sync(c);
  c.realism.colour_time_offset_s = 1.0 / 30.0;
  const RecordingGenerator late(c);
  const std::size_t i = 96;
  const GeneratedFrame f = late.frame(i), same_time = sync.frame(i), next = sync.frame(i + 1);
  EXPECT_NEAR(f.rgb_time, f.time + 1.0 / 30.0, 1e-12);
  EXPECT_TRUE(f.camera_from_head.isApprox(same_time.camera_from_head));
  EXPECT_TRUE(f.camera_from_head_rgb.isApprox(next.camera_from_head, 1e-9));
  EXPECT_GT((f.camera_from_head_rgb.translation() - f.camera_from_head.translation()).norm(), 0.005);
  // Depth is that of its own instant, unchanged; colour is the next frame's (up to its
  // sensor noise, a few levels): count the values that differ by more than noise can.
  EXPECT_EQ(cv::norm(f.depth_mm, same_time.depth_mm, cv::NORM_INF), 0.0);
  auto moved = [](const cv::Mat& a, const cv::Mat& b) {
    cv::Mat diff;
    cv::absdiff(a, b, diff);
    return cv::countNonZero(diff.reshape(1) > 25);
  };
  const int to_next = moved(f.rgb, next.rgb), to_same = moved(f.rgb, same_time.rgb);
  EXPECT_GT(to_same, 1000);
  EXPECT_LT(to_next, to_same / 20) << to_next << " vs " << to_same;
  // Between samples the pose is interpolated as tf does.
  const Eigen::Isometry3d mid = interpolatePose(sync.trajectory(), sync.trajectory()[i].time + 0.5 / 30.0);
  const Eigen::Vector3d a = sync.trajectory()[i].camera_from_head.translation(),
                        b = next.camera_from_head.translation();
  EXPECT_LT((mid.translation() - 0.5 * (a + b)).norm(), 1e-12);
}

TEST(Realism, AutoExposureDriftsAndSteps) {
  const ExposureDrift drift(3, 20.0), same(3, 20.0), other(4, 20.0);
  double lo = 1e9, hi = 0, max_step = 0, previous = drift.gain(0);
  for (int i = 0; i < 600; ++i) {
    const double g = drift.gain(i / 30.0);
    EXPECT_EQ(g, same.gain(i / 30.0));
    lo = std::min(lo, g);
    hi = std::max(hi, g);
    max_step = std::max(max_step, std::abs(g - previous));
    previous = g;
  }
  EXPECT_GT(hi / lo, 1.1);   // it changes visibly over 20 s
  EXPECT_LT(hi / lo, 2.5);   // within what a camera's auto-exposure does
  EXPECT_LT(max_step, 0.1);  // settling over several frames, not jumping
  EXPECT_NE(drift.gain(5.0), other.gain(5.0));
}

TEST(Realism, TheDistanceScriptGoesFromHalfAMetreToOnePointTwo) {
  MotionParams p;
  p.script = "distance";
  const Trajectory t = makeTrajectory(p);
  EXPECT_EQ(t.size(), 600u);
  double near = 1e9, far = 0, max_step = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double z = t[i].camera_from_head.translation().z();
    near = std::min(near, z);
    far = std::max(far, z);
    if (i)
      max_step =
          std::max(max_step, (t[i].camera_from_head.translation() - t[i - 1].camera_from_head.translation()).norm());
  }
  EXPECT_NEAR(near, 0.5, 0.02);
  EXPECT_NEAR(far, 1.2, 0.02);
  EXPECT_LT(max_step, 0.005);  // slowly: under 5 mm per frame
  p.script = "live";
  p.distance_m = 1.1;
  EXPECT_NEAR(makeTrajectory(p)[0].camera_from_head.translation().z(), 1.1, 1e-12);
}

// The simulated Kinect's fixed pattern is what calibrate_depth_pattern recovers from the
// sensor's wall script: a test of the calibration on the simulator's own noise (quantised
// disparity, lateral jitter, a lens) against the pattern the simulator adds. Each view's
// plane absorbs the pattern's mean and tilt, so both are compared after removing their own
// best plane over the image.
TEST(Realism, TheSensorsFixedPatternIsCalibratedFromItsWall) {
  RecordingConfig c;
  applyRealism("real", c);
  LensCamera cam = c.camera;  // the Kinect lens, at a quarter of the pixels
  cam.width = 160, cam.height = 120, cam.fx = cam.fy = 131.25, cam.cx = 80, cam.cy = 60;
  c.noise.pattern_seed = 3;
  const cv::Mat pattern = fixedNoisePattern(cv::Size(cam.width, cam.height), c.noise);
  marvis_tracking::CameraCalibration calibration;
  calibration.width = cam.width, calibration.height = cam.height;
  calibration.K = {cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1};
  calibration.D.assign(cam.D.begin(), cam.D.end());
  auto calibrator = marvis_tracking::DepthPatternCalibrator::create(calibration).value();
  cv::Mat clean, cos_incidence;
  constexpr int kViews = 360;  // as make depth-pattern records
  for (int i = 0; i < kViews; ++i) {
    renderWall(cam, wallCalibrationView(i / 30.0, kViews / 30.0), clean, cos_incidence);
    KinectNoiseModel noise(c.noise, 1000 + i, pattern);
    const auto fit = calibrator.add(noise.apply(clean, cos_incidence));
    ASSERT_TRUE(fit.ok()) << i << ": " << fit.error();
  }
  const marvis_tracking::DepthPattern estimate = calibrator.finish(20).value();
  // At 0.8 m: the simulator's error per pixel, and the calibration's.
  const double z = 0.8, sigma = gaussianAxialSigma(z, c.noise);
  cv::Mat truth(cam.height, cam.width, CV_64FC1), found(cam.height, cam.width, CV_64FC1);
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      truth.at<double>(y, x) = sigma * pattern.at<float>(y, x);
      found.at<double>(y, x) = estimate.errorAt(x, y, float(z));
    }
  auto withoutPlane = [&](const cv::Mat& m) {  // least squares a + b x + c y, taken off
    cv::Mat A(int(m.total()), 3, CV_64FC1), b = m.reshape(1, int(m.total())), coef;
    for (int i = 0; i < A.rows; ++i)
      A.at<double>(i, 0) = 1, A.at<double>(i, 1) = i % m.cols, A.at<double>(i, 2) = i / m.cols;
    cv::solve(A, b, coef, cv::DECOMP_SVD);
    return cv::Mat(b - A * coef);
  };
  const cv::Mat t = withoutPlane(truth), f = withoutPlane(found);
  const double truth_rms = cv::norm(t) / std::sqrt(double(t.total()));
  const double miss_rms = cv::norm(t - f) / std::sqrt(double(t.total()));
  EXPECT_GT(truth_rms, 0.0006);  // the pattern is there: 0.6 sigma or so
  EXPECT_LT(miss_rms, 0.2 * truth_rms) << "pattern " << truth_rms * 1000 << " mm RMS, missed by " << miss_rms * 1000;
  RecordProperty("pattern_um", int(truth_rms * 1e6));
  RecordProperty("missed_um", int(miss_rms * 1e6));
}

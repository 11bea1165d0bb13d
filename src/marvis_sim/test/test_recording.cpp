#include "marvis_sim/recording.hpp"

#include <gtest/gtest.h>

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

int headPixels(const GeneratedFrame& f) { return cv::countNonZero(f.label == 1); }

double maxStepMm(const Trajectory& t) {
  double best = 0;
  for (std::size_t i = 1; i < t.size(); ++i)
    best = std::max(best, (t[i].camera_from_head.translation() - t[i - 1].camera_from_head.translation()).norm());
  return best * 1000.0;
}
}  // namespace

TEST(Recording, FramesAreDeterministicPerSeed) {
  RecordingConfig c = headsqConfig("live", 0.2);
  c.motion.seed = 5;
  const RecordingGenerator a(c), b(c);
  const GeneratedFrame fa = a.frame(3), fb = b.frame(3);
  EXPECT_EQ(cv::norm(fa.rgb, fb.rgb, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(fa.depth_mm, fb.depth_mm, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(fa.probe_rgb, fb.probe_rgb, cv::NORM_INF), 0.0);
  c.motion.seed = 6;
  const RecordingGenerator other(c);
  EXPECT_GT(cv::norm(fa.depth_mm, other.frame(3).depth_mm, cv::NORM_INF), 0.0);
  // The ground truth is the trajectory's pose, and the depth of the head agrees with it.
  EXPECT_TRUE(fa.camera_from_head.isApprox(a.trajectory()[3].camera_from_head));
  EXPECT_GT(headPixels(fa), 5000);
}

TEST(Recording, ScriptsDoWhatTheySay) {
  MotionParams p;
  p.script = "scan";
  const Trajectory scan = makeTrajectory(p);
  EXPECT_EQ(scan.size(), 450u);  // 15 s at 30 Hz
  double max_angle = 0;
  for (const PoseSample& s : scan) max_angle = std::max(max_angle, faceAngleToCamera(s.camera_from_head));
  EXPECT_GT(max_angle, 38.0);
  EXPECT_LT(max_angle, 46.0);  // +/-40 yaw combined with +/-20 pitch, never at both peaks
  // `fast` moves far more per frame than projective ICP's 10 mm gate; `live` far less.
  p.script = "fast";
  EXPECT_GT(maxStepMm(makeTrajectory(p)), 12.0);
  p.script = "live";
  EXPECT_LT(maxStepMm(makeTrajectory(p)), 3.0);
  EXPECT_EQ(makeTrajectory(p).size(), 600u);
  EXPECT_THROW(defaultDuration("dance"), std::invalid_argument);
}

TEST(Recording, TheHeadLeavesAndReturnsAndTheHandOccludes) {
  const RecordingGenerator leave(headsqConfig("leave"));
  EXPECT_GT(headPixels(leave.frame(0)), 5000);
  EXPECT_EQ(headPixels(leave.frame(165)), 0);     // t = 5.5 s: out of view
  EXPECT_GT(headPixels(leave.frame(300)), 5000);  // t = 10 s: back
  const RecordingGenerator occlusion(headsqConfig("occlusion"));
  const GeneratedFrame before = occlusion.frame(60), during = occlusion.frame(127);  // 2 s, 4.2 s
  EXPECT_FALSE(before.occluder_present);
  ASSERT_TRUE(during.occluder_present);
  EXPECT_GT(cv::countNonZero(during.label == 2), 2000);
  EXPECT_LT(headPixels(during), headPixels(before));  // the hand hides part of the face
}

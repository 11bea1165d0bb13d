// Everything a recording is made of, ROS-free: the configuration, the fixed rig (RGB-D
// camera and light-probe camera in the world frame) and deterministic frame generation.
#pragma once

#include "marvis_lighting/mirror_ball.hpp"
#include "marvis_sim/head_model.hpp"
#include "marvis_sim/kinect_noise.hpp"
#include "marvis_sim/motion.hpp"
#include "marvis_sim/scene.hpp"
#include "marvis_tracking/camera_tf_layout.hpp"

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace marvis_sim {

struct HeadPreset {
  std::string name, file;  // file relative to the data folder's volumes/
  float iso;
  HeadAnatomy anatomy;
};
// Known heads of ../shared/data/volumes: headsq (CT) and chris_t1 (MRI).
const HeadPreset* findHeadPreset(const std::string& name);

// What makes a recording harder and closer to a real scene than the clean default: the
// patient's body and chair, a fixed-pattern part of the depth noise (KinectNoiseParams),
// lens distortion (LensCamera::D), colour captured at another instant than depth, and
// auto-exposure. applyRealism sets all of them from a preset; each can be changed after.
struct RealismParams {
  bool body = false;  // neck, shoulders, torso and a chair back
  BodyParams body_params;
  double colour_time_offset_s = 0;  // colour captured (and stamped) this long after depth
  bool auto_exposure = false;       // exposure gain drifting slowly and stepping (ExposureDrift)
};

// Auto-exposure over a recording: a slow drift of +-6 % and a step of up to +-15 % every
// 3-6 s (the camera re-adjusting), each settling over 0.3 s. Deterministic for a seed.
class ExposureDrift {
 public:
  ExposureDrift(std::uint64_t seed, double duration_s);
  double gain(double t) const;

 private:
  double drift_period_s_ = 13, drift_phase_ = 0;
  std::vector<std::pair<double, double>> steps_;  // (time, log gain change)
};

struct RecordingConfig;
// "clean": today's recordings (nothing of RealismParams, ideal lens, independent noise).
// "real": everything on: body and chair, 35 % of the depth noise variance a fixed pattern and
// 10 % row banding, the lens of a Kinect v1 RGB camera (Burrus' calibration: k1 0.2645,
// k2 -0.8399, p1 -0.0020, p2 0.0014, k3 0.9119), colour 12 ms after depth, auto-exposure.
// Throws std::invalid_argument on another name.
void applyRealism(const std::string& preset, RecordingConfig& config);

struct RecordingConfig {
  std::string volume_path;
  float iso_value = 500.0f;
  HeadAnatomy anatomy;
  std::string environment_path;  // HDR lat-long map
  std::string face_photo_path;   // empty: plain skin
  MotionParams motion;
  std::string trajectory_path;  // TUM file; overrides the motion script when set
  LensCamera camera;
  KinectNoiseParams noise;
  double exposure = 0;  // 0: automatic (frontal skin at about 35 % linear)
  // Light-probe camera: a mirror ball seen by a telecentric webcam.
  cv::Size probe_size{640, 480};
  double probe_radius_px = 150;
  double probe_exposure = 0;  // 0: automatic (mean radiance to 18 % grey)
  double probe_noise = 0.004;
  // Exposure bracketing (issue 17): frame i's probe exposure is probe_exposure /
  // 2^(stops (i mod n)); n = 1: every frame at probe_exposure.
  int probe_bracket = 1;
  double probe_bracket_stops = 4.5;
  RealismParams realism;  // all off: the clean recordings
};

// The fixed rig, in the world frame (x forward, y left, z up; REP 103).
struct Rig {
  Eigen::Isometry3d world_from_camera_link;
  Eigen::Isometry3d camera_link_from_rgb_optical;
  Eigen::Isometry3d world_from_probe_optical;
};
Rig defaultRig();
// One transform of depth_capture's static camera layout as an Eigen pose (child in parent).
Eigen::Isometry3d toIsometry(const marvis_tracking::StaticTransform& t);
// Rotation from an optical frame (x right, y down, z forward) to its body frame (x forward).
Eigen::Matrix3d bodyFromOptical();

struct GeneratedFrame {
  double time = 0;                         // of the depth image (and the ground truth)
  Eigen::Isometry3d camera_from_head;      // ground truth, colour optical frame
  double rgb_time = 0;                     // when the colour image was captured
  Eigen::Isometry3d camera_from_head_rgb;  // the head's pose in the colour image
  double exposure_gain = 1;                // auto-exposure's gain on the colour image
  cv::Mat rgb;                             // CV_8UC3 RGB
  cv::Mat depth_mm;                        // CV_16UC1, registered to colour
  cv::Mat probe_rgb;                       // CV_8UC3 RGB
  double probe_exposure = 1;               // its exposure (a bracket cycles it)
  cv::Mat label;                           // CV_8UC1 of depth: 0 background, 1 head, 2 hand, 3 body, 4 chair
  cv::Mat occluder_rgb;                    // CV_8UC1 of colour: 255 where the hand is seen
  bool occluder_present = false;
};

class RecordingGenerator {
 public:
  explicit RecordingGenerator(const RecordingConfig& config);
  ~RecordingGenerator();

  std::size_t frameCount() const { return trajectory_.size(); }
  const Trajectory& trajectory() const { return trajectory_; }
  // Deterministic for the configuration's seed and the frame index.
  GeneratedFrame frame(std::size_t index) const;

  cv::Mat background() const;  // the static scene without head, noise-free, RGB
  const HeadModel& head() const { return *head_; }
  const Rig& rig() const { return rig_; }
  const RecordingConfig& config() const { return config_; }
  const SceneLighting& lighting() const { return lighting_; }
  const marvis_lighting::MirrorBallView& probeView() const { return probe_view_; }
  double probeExposure() const { return probe_exposure_; }

 private:
  RecordingConfig config_;
  Rig rig_;
  std::unique_ptr<HeadModel> head_;
  std::unique_ptr<FaceTexture> texture_;
  SceneLighting lighting_;
  std::unique_ptr<SceneRenderer> renderer_;
  Trajectory trajectory_;
  marvis_lighting::MirrorBallView probe_view_;
  cv::Mat probe_linear_;
  double probe_exposure_ = 1;
  cv::Mat depth_pattern_;  // the depth noise's fixed part, made once
  std::unique_ptr<ExposureDrift> exposure_drift_;
};

}  // namespace marvis_sim

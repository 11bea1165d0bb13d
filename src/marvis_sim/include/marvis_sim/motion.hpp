// Head trajectories in front of a fixed camera: the pose of the head frame in the colour
// camera's optical frame (x right, y down, z forward) at 30 Hz.
#pragma once

#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace marvis_sim {

struct PoseSample {
  double time = 0;  // seconds from the start
  Eigen::Isometry3d camera_from_head = Eigen::Isometry3d::Identity();
};
using Trajectory = std::vector<PoseSample>;

// Built-in motion scripts:
//  scan      slow turns, +/-40 deg yaw and +/-20 deg pitch (about 15 s, for reconstruction)
//  live      natural small head motion (about 20 s)
//  fast      small motion with bursts of fast translation and rotation (about 15 s)
//  occlusion small motion while a hand passes in front of the face (about 12 s)
//  leave     the head leaves the view sideways and comes back (about 14 s)
//  still     the neutral pose, not moving (noise measurements)
//  scan_live a scan of scan_s seconds, then live motion: what a session looks like from the
//            start (the tracker reconstructs, registers the volume, then tracks; about 27.5 s)
//  scan_occlusion  a scan of scan_s seconds, then `occlusion` (the chain's occlusion test)
//  distance  gentle motion while the head moves slowly from 0.5 m to 1.2 m and back (20 s;
//            distance_m does not apply)
struct MotionParams {
  std::string script = "live";
  double duration_s = 0;  // 0: the script's own length
  double fps = 30.0;
  std::uint64_t seed = 1;
  double distance_m = 0.75;  // head centre in front of the camera at the neutral pose
  double scan_s = 7.5;       // scan_live: length of the scan (one full turn left and right)
};

double defaultDuration(const std::string& script);  // throws on an unknown script
bool isKnownScript(const std::string& script);

// Head facing the camera, upright, at distance_m on the optical axis.
Eigen::Isometry3d neutralPose(double distance_m);

Trajectory makeTrajectory(const MotionParams& params);

// The pose at time t (seconds from the start) between the trajectory's samples: linear in
// translation, slerp in rotation, as tf interpolates; extrapolated from the end segments.
Eigen::Isometry3d interpolatePose(const Trajectory& trajectory, double t);

// TUM RGB-D format: "time tx ty tz qx qy qz qw" per line, '#' comments. Loading resamples
// to params.fps (linear / slerp) from the first to the last time.
constexpr double kMaxTrajectoryFrames = 1e5;  // 55 min at 30 Hz: a longer span is a corrupt file
Trajectory loadTrajectory(const std::string& path, double fps);
void saveTrajectory(const Trajectory& trajectory, const std::string& path, double time_offset = 0);

// Angle (degrees) between the head's forward axis and the direction from the head to the camera.
double faceAngleToCamera(const Eigen::Isometry3d& camera_from_head);

// Hand occluder of the `occlusion` script at time t (of `scan_occlusion`: after its scan of
// scan_s seconds): its pose in the camera frame, or false when no hand is in the scene.
bool occluderPose(const std::string& script, double t, Eigen::Isometry3d& camera_from_hand, double scan_s = 0);

}  // namespace marvis_sim

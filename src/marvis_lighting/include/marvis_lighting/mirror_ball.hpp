// Synthetic light-probe photographs: an ideal mirror ball reflecting an environment map,
// seen by an orthographic (telecentric) camera, then turned into an 8-bit webcam image.
#pragma once

#include "marvis_lighting/environment_map.hpp"

#include <opencv2/core.hpp>

#include <Eigen/Core>

#include <cstdint>

namespace marvis_lighting {

struct MirrorBallView {
  cv::Size image_size{640, 480};
  Eigen::Vector2d centre{320, 240};  // ball centre in pixels
  double radius_px = 150;            // ball radius in pixels
  // Rotation taking directions in the camera's optical frame (x right, y down, z forward)
  // into the environment's frame.
  Eigen::Matrix3d R_env_camera = Eigen::Matrix3d::Identity();
  int supersample = 4;  // samples per pixel side (anti-aliasing)
  double reflectance = 1.0;
};

// The ball filling a w x w image exactly, in the pixel convention of cropBall and the SH
// probe tables (pixel centres at integers, the disc spanning [-0.5, w - 0.5]).
MirrorBallView cropView(int w, const Eigen::Matrix3d& R_env_camera, int supersample = 4);

// Direction (camera optical frame) that the ball reflects towards the camera at normalised
// ball coordinates (a, b), a^2 + b^2 <= 1: exact mirror reflection of the view ray.
Eigen::Vector3d mirrorBallDirection(double a, double b);

// Linear RGB radiance image (CV_32FC3, RGB), black outside the ball.
cv::Mat renderMirrorBall(const EnvironmentMap& env, const MirrorBallView& view);

// Webcam model: linear value * exposure (+ Gaussian noise of sigma, in linear units),
// clipped to [0, 1], gamma-encoded (1/gamma), quantised to 8 bits. Deterministic per seed.
cv::Mat toLdr8(const cv::Mat& linear_rgb, double exposure, double gamma = 2.2, double noise_sigma = 0.0,
               std::uint64_t seed = 0);

}  // namespace marvis_lighting

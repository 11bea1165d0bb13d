// An independent light-probe renderer for scoring the SH estimator: a pinhole camera at a
// real distance from a chrome ball, one ray per sample, exact ray-sphere intersection and
// mirror reflection, bilinear lookup in a lat-long HDR map. It shares no code with the
// estimator's library (mirror_ball, environment_map, spherical_harmonics, light_probe), so
// that a wrong mapping there cannot cancel out; it is compiled into the bench and the tests
// only.
//
// Lat-long convention (the `world` frame of the recordings, z up): column coordinate
// u in [0, 1) left to right has azimuth phi = pi (1 - 2u) about +z, so u = 0.5 (the map's
// centre) looks along +x, u = 0.75 along -y, u = 0 and 1 along -x; row coordinate v in
// [0, 1] top to bottom has polar angle theta = pi v from +z (v = 0 straight up).
// Direction = (sin theta cos phi, sin theta sin phi, cos theta).
#pragma once
#include "marvis_msgs/pinhole_camera.h"
#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <functional>
#include <string>

namespace probe_rt {

// Linear RGB radiance, CV_32FC3 in RGB order, width = 2 x height.
struct LatLongMap {
  cv::Mat rgb;
};

Eigen::Vector3d directionAt(double u, double v);
void coordinatesOf(const Eigen::Vector3d& dir, double& u, double& v);

// Reads a Radiance .hdr (or any float image); throws std::runtime_error if it is not one.
LatLongMap readLatLong(const std::string& path);
// Bilinear lookup (wraps in azimuth, clamps at the poles).
Eigen::Vector3d lookup(const LatLongMap& map, const Eigen::Vector3d& dir);
// A map of `width` x width/2 pixels holding the mean of f over s x s samples per pixel.
LatLongMap tabulate(int width, const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& f, int s = 4);

using marvis::PinholeCamera;

struct ProbeScene {
  PinholeCamera camera{1280, 720, 1000, 1000, 639.5, 359.5};
  Eigen::Vector3d ball_centre{0.03, -0.02, 0.45};  // camera optical frame (x right, y down, z ahead), m
  double ball_radius = 0.05;                       // m
  // Rotation taking camera-frame directions into the environment's frame.
  Eigen::Matrix3d R_env_camera = Eigen::Matrix3d::Identity();
  int samples = 4;                         // per pixel side, stratified
  Eigen::Vector3d wall{0.05, 0.05, 0.05};  // radiance of the wall behind the ball
};

// Direction (camera frame) of the radiance a camera ray `ray` (unit) sees on the ball; false
// when it misses the ball.
bool reflectedDirection(const ProbeScene& scene, const Eigen::Vector3d& ray, Eigen::Vector3d& reflected);
// The linear HDR image the probe camera delivers (CV_32FC3, RGB).
cv::Mat renderProbe(const LatLongMap& env, const ProbeScene& scene);
// The ball's outline in the image (x, y, radius in pixels): the least-squares circle through
// its silhouette (an ellipse off the axis), what a circle detector should find.
Eigen::Vector3d silhouette(const ProbeScene& scene);
// Webcam: linear * exposure (+ Gaussian noise of `noise` in linear units, fixed by `seed`),
// clipped to [0, 1], gamma 1/2.2, rounded to 8 bits (CV_8UC3, RGB).
cv::Mat toWebcam8(const cv::Mat& linear_rgb, double exposure, double gamma = 2.2, double noise = 0, unsigned seed = 0);

}  // namespace probe_rt

// The simulated scene seen by the RGB-D camera: a real head (iso-surface of a CT/MRI),
// textured with a real face photo, lit by the diffuse SH lighting of a real HDR environment,
// in front of a static background, optionally with a hand-like occluder.
#pragma once

#include "marvis_lighting/environment_map.hpp"
#include "marvis_msgs/pinhole_camera.h"
#include "marvis_sim/head_model.hpp"

#include <opencv2/core.hpp>

#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <random>
#include <vector>

namespace marvis_sim {

// The simulated raw camera: the one pinhole model (marvis_msgs/pinhole_camera.h; a Kinect's
// 640x480 at 525 px by default) behind a lens.
struct LensCamera : marvis::PinholeCamera {
  LensCamera() : marvis::PinholeCamera{640, 480, 525.0, 525.0, 320.0, 240.0} {}
  // Lens distortion, plumb_bob as in OpenCV and camera_info: k1, k2, p1, p2, k3 (all 0: none).
  std::array<double, 5> D{{0, 0, 0, 0, 0}};
  bool distorted() const { return D != std::array<double, 5>{{0, 0, 0, 0, 0}}; }
  // Normalised image coordinates (z = 1) through the lens: where plumb_bob puts them.
  Eigen::Vector2d distort(const Eigen::Vector2d& m) const;
  // The ray (z = 1) that the pixel (u, v) sees: the distortion undone by Newton's method;
  // NaN where the lens model has no preimage.
  Eigen::Vector3d ray(double u, double v) const {
    if (!distorted()) return {(u - cx) / fx, (v - cy) / fy, 1.0};
    return undistortedRay(u, v);
  }
  Eigen::Vector2d project(const Eigen::Vector3d& p_camera) const;  // pixel of a point (lens included)

 private:
  Eigen::Vector3d undistortedRay(double u, double v) const;
};

// Albedo of the head: a face photo projected along the head's forward axis onto the face,
// blended into a matching skin tone elsewhere.
class FaceTexture {
 public:
  // photo_rgb: CV_8UC3 RGB; face_box: the face in the photo (e.g. from the Haar cascade);
  // nose_tip: head-frame nose position; face_width_m: physical width of face_box.
  FaceTexture(const cv::Mat& photo_rgb, const cv::Rect& face_box, const Eigen::Vector3d& nose_tip,
              double face_width_m = 0.135);
  FaceTexture();  // plain skin, no photo

  // Linear RGB albedo at a head-frame point with outward normal n.
  Eigen::Vector3d albedo(const Eigen::Vector3d& p_head, const Eigen::Vector3d& n_head) const;
  const Eigen::Vector3d& skinTone() const { return skin_; }

 private:
  cv::Mat photo_linear_;  // CV_32FC3
  Eigen::Vector2d nose_px_ = Eigen::Vector2d::Zero(), box_centre_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d box_half_ = Eigen::Vector2d::Ones();
  Eigen::Vector3d nose_tip_ = Eigen::Vector3d::Zero();
  double px_per_m_ = 1.0;
  Eigen::Vector3d skin_{0.45, 0.3, 0.24};
};

struct SceneLighting {
  marvis_lighting::EnvironmentMap environment;                   // radiance in the world frame (z up)
  marvis_lighting::ShCoefficients sh_world;                      // its exact SH projection
  Eigen::Matrix3d R_world_camera = Eigen::Matrix3d::Identity();  // camera optical -> world
  double exposure = 1.0;                                         // linear radiance -> sensor value
  double colour_noise = 0.004;                                   // sensor noise, linear units
};

struct RenderedFrame {
  cv::Mat rgb;            // CV_8UC3, RGB
  cv::Mat depth_m;        // CV_32FC1, clean range along the optical axis, 0 = nothing
  cv::Mat cos_incidence;  // CV_32FC1
  cv::Mat label;          // CV_8UC1: 0 background, 1 head, 2 occluder, 3 body, 4 chair
  cv::Mat occluder;       // CV_8UC1: 255 where the occluder is seen (it is in front of all else)
};

// Neck, shoulders and torso of the patient and the back of the chair behind them (smooth
// proxies), posed from the head: the neck joins the head to the torso, the torso turns with
// a share of the head's rotation and follows its translation, the chair is fixed to the torso.
struct BodyParams {
  double neck_radius = 0.055, shoulder_radius = 0.055, shoulder_half_width = 0.12;
  double shoulder_drop = 0.12;                       // shoulder line below the skin box
  Eigen::Vector3d torso_semi_axes{0.11, 0.2, 0.3};   // forward, left, up (metres)
  double torso_turn_share = 0.3;                     // of the head's rotation from facing the camera
  Eigen::Vector3d clothing_albedo{0.16, 0.2, 0.32};  // plain shirt, linear RGB
  Eigen::Vector3d chair_albedo{0.05, 0.05, 0.06};
};

// The body in the camera frame for one head pose.
struct PosedBody {
  Eigen::Vector3d neck_top, neck_bottom, shoulder_left, shoulder_right;
  Eigen::Isometry3d camera_from_torso;  // torso frame: x forward, y left, z up, at its centre
  Eigen::Isometry3d camera_from_chair;  // chair back: a box about its centre
  Eigen::Vector3d chair_half_extents;
};
// skin_bounds: the head's skin box (head frame); the neck grows out of its bottom.
PosedBody poseBody(const BodyParams& body, const Eigen::AlignedBox3d& skin_bounds,
                   const Eigen::Isometry3d& camera_from_head);
enum class BodyPart { None, Neck, Torso, Chair };
// Nearest hit along origin + t dir (camera frame, t in units of |dir|), outward unit normal.
BodyPart intersectBody(const PosedBody& body, const BodyParams& params, const Eigen::Vector3d& origin,
                       const Eigen::Vector3d& dir, double& t, Eigen::Vector3d& normal);

class SceneRenderer {
 public:
  SceneRenderer(const LensCamera& camera, const HeadModel& head, const FaceTexture& texture,
                const SceneLighting& lighting, double wall_distance_m = 2.2);

  // Renders one frame with the head at camera_from_head and, if given, the hand occluder;
  // exposure_gain scales the exposure (auto-exposure).
  RenderedFrame render(const Eigen::Isometry3d& camera_from_head, const Eigen::Isometry3d* camera_from_hand,
                       std::uint64_t noise_seed, double exposure_gain = 1.0) const;

  // Adds the patient's body and chair (posed from the head each frame) to every frame.
  void setBody(const BodyParams& body) {
    body_ = body;
    has_body_ = true;
  }

  // The static background alone (no head, no hand), noise-free: for compositing.
  cv::Mat background() const;

  const LensCamera& camera() const { return camera_; }

 private:
  Eigen::Vector3d shade(const Eigen::Vector3d& albedo, const Eigen::Vector3d& normal_camera) const;

  LensCamera camera_;
  const HeadModel& head_;
  const FaceTexture& texture_;
  const SceneLighting& lighting_;
  std::vector<Eigen::Vector3d> rays_;  // per pixel, row-major: the lens applied once
  cv::Mat background_linear_, background_depth_, background_cos_;
  BodyParams body_;
  bool has_body_ = false;
};

// A flat wall filling the view, as a user records it to calibrate the depth sensor's fixed
// pattern (marvis_tracking/depth_pattern.hpp): `distance_m` along the optical axis, its
// normal turned `tilt_x_rad` about the camera's x axis and `tilt_y_rad` about its y axis.
struct WallView {
  double distance_m = 0.75, tilt_x_rad = 0, tilt_y_rad = 0;
};
// The calibration script at time t of `duration_s`: the wall from 0.5 m to 1.1 m and back,
// tilted by up to 14 deg about both axes.
WallView wallCalibrationView(double t_s, double duration_s);
// The wall's exact range through the lens (CV_32FC1 m, NaN where a ray misses it) and the
// cosine of each ray's incidence (CV_32FC1): KinectNoiseModel::apply's inputs.
void renderWall(const LensCamera& camera, const WallView& wall, cv::Mat& depth_m, cv::Mat& cos_incidence);

// Linear sensor value -> 8-bit sRGB-like (gamma 2.2) with clipping.
std::uint8_t encodeGamma(double linear);

// Hand-like occluder: a palm and five fingers (capsules), in its own frame (metres).
bool intersectHand(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double& t, Eigen::Vector3d& normal);

}  // namespace marvis_sim

// Registration of a medical volume to the patient's reference model (the
// dissertation's Algorithm 2 and beyond it), ROS-free. The result is the placement T_med = patient_head_from_volume =
// [R diag(s) | t]: the volume's physical frame (LPS, metres) in the model frame of the tracker
// (patient_head: x anterior, y to the patient's left, z superior, as the head faced the
// camera when reconstruction began), so that T_live * T_med places the volume in the camera.
//
//  - coarse (Algorithm 2): R_0 from the volume's anatomical axes; the head's own orientation
//    in the model frame is the identity by the frame's definition (R_roi = I); the scale from
//    the extents of the model and of the volume's front skin (generic volumes only); the
//    translation from the faces' profiles (forehead, nose, lips, chin at their middle) laid on
//    each other;
//  - fine: the model's points registered to the volume's skin (skin_surface.hpp) by trimmed
//    point-to-plane ICP from several starts about the coarse placement (rigid for the
//    patient's own scan, optionally with a scale per volume axis for a generic head), the
//    start with the most inliers winning. The model is the part of the head the camera saw,
//    the skin the whole head, so every model point has its match on the skin but not the
//    reverse: the model is what moves.
#pragma once

#include "marvis_render/skin_surface.hpp"

#include <Eigen/Geometry>

#include <memory>
#include <string>
#include <vector>

namespace marvis_render {

// Where the volume's anatomy points, as unit directions in its physical frame (LPS): e.g.
// anterior -y and superior +z for a volume in the standard orientation.
struct VolumeAnatomy {
  Eigen::Vector3d anterior{0, -1, 0};
  Eigen::Vector3d superior{0, 0, 1};
};
// R_0: rotates the volume's directions into the head frame (anterior -> x, left -> y,
// superior -> z). Throws std::invalid_argument when the two directions are not orthogonal axes.
Eigen::Matrix3d presetRotation(const VolumeAnatomy& anatomy);

// The rotation nearest to m (Frobenius norm): the polar factor of m, a mirror turned away.
// The mean of rotations is the nearest rotation to their sum.
Eigen::Matrix3d nearestRotation(const Eigen::Matrix3d& m);

// patient_head_from_volume = [rotation * diag(scale) | translation]; metres.
struct Placement {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();  // along the volume's own axes
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Affine3d matrix() const;
  // From a 4x4 [A | t]: A's polar decomposition into a rotation and a diagonal scale. Throws
  // std::invalid_argument (saying why) unless A is a rotation times a positive diagonal scale
  // (within `tolerance`, relative) and every entry is finite: a shear or a mirror is refused.
  static Placement fromMatrix(const Eigen::Matrix4d& m, double tolerance = 1e-3);
};

struct CoarseParams {
  VolumeAnatomy anatomy;
  bool estimate_scale = false;  // a generic volume: scale it to the model's extents
  // The volume's skin compared with the model is what faces forward as far as the model's
  // surface does (normal . anterior above the model's 5 % quantile); -1: all of it.
  float front_min_cos = 0.f;
  // The translation: the profile of each face (the most anterior point per height, within
  // profile_half_width of the face's middle) slid over the other's by up to profile_max_shift.
  float profile_half_width = 0.01f;
  float profile_bin = 0.001f;
  float profile_max_shift = 0.08f;
  float profile_min_overlap = 0.06f;
};

// Algorithm 2 on oriented points (model in patient_head, skin in the volume frame; metres).
// Throws std::invalid_argument when either is empty.
Placement coarseRegistration(const OrientedPoints& model, const OrientedPoints& skin, const CoarseParams& params);

struct FineParams {
  bool estimate_scale = false;        // also a scale per volume axis (generic volumes)
  float max_scale_change = 0.25f;     // ... within this fraction of the start's
  float trim = 0.9f;                  // share of the correspondences kept (the closest)
  float start_gate = 0.04f;           // correspondence distance (m) at the first iteration ...
  float final_gate = 0.006f;          // ... shrinking to this
  float max_normal_angle_deg = 60.f;  // between a model normal and its skin point's
  float inlier_distance = 0.003f;     // the score: model points within this of the skin
  // Starts: the coarse placement turned about the model's centre by every combination of these
  // (degrees about the head's z, y, x axes).
  std::vector<float> start_yaw_deg{0.f, -25.f, 25.f};
  std::vector<float> start_pitch_deg{0.f, -20.f, 20.f};
  std::vector<float> start_roll_deg{0.f};
  float sample_step = 0.004f;   // model points for the starts: one per cube of this (m) ...
  int max_start_points = 1500;  // ... at most this many
  int start_iterations = 25;
  int refined_starts = 3;      // the best starts refined with ...
  float refine_step = 0.002f;  // ... one model point per cube of this (m)
  int max_refine_points = 12000;
  int refine_iterations = 20;
  // Converged when at least this share of the model lies within inlier_distance of the skin
  // and the trimmed residual is at most max_rms (m).
  float min_inlier_ratio = 0.5f;
  float max_rms = 0.0025f;
  int threads = 0;  // OpenMP threads over the starts; 0: OpenMP's default
};

struct RegistrationResult {
  Placement placement;
  bool converged = false;
  double rms_mm = 0;           // trimmed point-to-plane residual of the final iteration
  double inlier_ratio = 0;     // share of the model within inlier_distance of the skin
  int start = -1, starts = 0;  // which start won, of how many
  double ms = 0;
  std::string message;  // what happened, with the figures
};

// The volume's skin, indexed once (a k-d tree) for any number of registrations.
class SkinRegistration {
 public:
  // Throws std::invalid_argument when the skin has fewer than 100 points.
  explicit SkinRegistration(OrientedPoints skin);
  ~SkinRegistration();
  SkinRegistration(SkinRegistration&&) noexcept;
  SkinRegistration& operator=(SkinRegistration&&) noexcept;

  // The placement that brings the model onto the skin, from `initial`. Throws
  // std::invalid_argument for a model with fewer than 100 points or non-finite values.
  RegistrationResult refine(const OrientedPoints& model, const Placement& initial, const FineParams& params) const;

  const OrientedPoints& skin() const;

  struct Index;  // the skin and its k-d tree (registration.cpp)

 private:
  std::unique_ptr<Index> index_;
};

}  // namespace marvis_render

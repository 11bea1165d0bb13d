// Global head-pose estimation for the tracker's re-initialisation (ICP lost after fast
// motion) and relocalisation (the head left the view and came back): the live vertex and
// normal maps are registered to the patient's own reference model without any prior pose.
//
// Method (Drost et al. 2010, "Model globally, match locally", with the vote spreading of
// Hinterstoisser et al. 2016): point-pair features (distance, the angles of both normals to
// the connecting line, the angle between the normals) of the voxel-sampled model are
// quantised into a dense table at train(); at estimate() every few live sample points vote,
// through the table, for (model point, rotation about the normal) pairs; the winning votes
// give pose hypotheses, which are clustered, refined by point-to-plane ICP against a
// nearest-point grid of the model and verified by the share of live points that lie within a
// few millimetres of the posed model with agreeing normals, times the share of the posed
// model that the camera should see and does see at its depth (no intrinsics needed: they are
// fitted to the vertex map). That product picks the answer; both shares are its confidence.
#pragma once

#include <opencv2/core.hpp>

#include <Eigen/Geometry>

#include <memory>
#include <optional>
#include <vector>

namespace marvis_tracking {

struct HeadPoseEstimatorParams {
  // Point-pair features.
  float sample_step = 0.010f;      // voxel size (m) of the model and live samples that vote; also the distance step
  float angle_step_deg = 12.0f;    // quantisation of the feature angles and of the rotation about the normal
  float spread_margin = 0.1f;      // a live feature within this fraction of a bin edge also looks up the neighbour bin
  int reference_stride = 5;        // every n-th live sample is a reference point that votes ...
  int max_references = 200;        // ... but no more than this many
  int max_scene_samples = 1500;    // live samples that vote (an even subset beyond); a head has several hundred
  int max_live_points = 6000;      // live points for ICP and verification (an even subset beyond)
  float max_pair_distance = 0.0f;  // metres; 0: the model's diameter
  int max_bin_entries = 25;        // a feature bin shared by more model pairs keeps an even subset of this many
  // Hypotheses.
  int peaks_per_reference = 2;      // best (model point, angle) cells kept per reference point
  float cluster_angle_deg = 15.0f;  // hypotheses closer than this and cluster_distance form one cluster
  float cluster_distance = 0.02f;   // metres, between the posed model centres
  int clusters_verified = 10;       // the best-voted clusters that are refined and verified
  // Refinement and verification.
  float verify_step = 0.004f;  // voxel size (m) of the live points used by ICP and verification
  float grid_cell = 0.003f;    // cell (m) of the model's nearest-point grid
  float grid_reach = 0.025f;   // how far (m) from the model the grid knows the nearest point
  int coarse_points = 800;     // live points (an even subset) with which every verified cluster is refined and scored
  int icp_iterations = 10;     // point-to-plane ICP steps per verified cluster
  float icp_start_distance = 0.02f;  // correspondence gate (m) of the first ICP step, shrinking to 2 inlier_distance
  int fine_icp_iterations = 4;       // steps of the winner with all live points, at the final gate
  float inlier_distance = 0.005f;    // a live point within this (m) of the posed model ...
  float inlier_normal_deg = 35.0f;   // ... whose normal agrees within this angle is an inlier
  // Acceptance.
  float min_inlier_ratio = 0.30f;    // answer only when at least this share of live points are inliers
  int min_inliers = 150;             // ... and at least this many (at verify_step spacing)
  float min_model_support = 0.6f;    // ... and this share of the model the camera should see is seen there
  float support_tolerance = 0.015f;  // metres between model and live depth that still count as seen there
  // The roi hint (e.g. the face detector's box): it chooses the points that vote.
  float roi_scale = 1.5f;    // the roi is grown about its centre by this factor (clipped to the image)
  bool roi_fallback = true;  // no confident pose from the roi: the whole image votes ...
  float roi_confirm_ratio =
      0.8f;         // ... and also when the roi's answer has fewer inliers than this (the better one wins)
  int threads = 0;  // OpenMP threads for the voting; 0: OpenMP's default
};

struct HeadPoseEstimate {
  Eigen::Isometry3f camera_from_model =
      Eigen::Isometry3f::Identity();                      // pose of the reference model's frame in the camera frame
  Eigen::Vector3f head_centre = Eigen::Vector3f::Zero();  // centre of the model's points, in the camera frame (metres)
  float inlier_ratio = 0;   // fraction of live points within the inlier distance of the posed model
  float model_support = 0;  // fraction of the posed model's camera-facing samples that the live depth shows there
  double ms = 0;            // time the estimate took
};

namespace head_pose {
struct Model;  // the trained model (head_pose_estimator.cpp)
}

class HeadPoseEstimator {
 public:
  // Throws std::invalid_argument when a parameter is out of range.
  explicit HeadPoseEstimator(const HeadPoseEstimatorParams& params = {});
  ~HeadPoseEstimator();
  HeadPoseEstimator(HeadPoseEstimator&&) noexcept;
  HeadPoseEstimator& operator=(HeadPoseEstimator&&) noexcept;

  // The patient's reference model: surface points and unit outward normals in the model frame (metres),
  // e.g. a few hundred thousand marching-cubes vertices; subsampled inside. Throws
  // std::invalid_argument on mismatched sizes, non-finite values or too small a model.
  void train(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals);
  bool trained() const;
  // Live vertex and normal maps (CV_32FC3, camera frame, metres; NaN where invalid; normals face the camera),
  // restricted to `roi` when it is non-empty: only the roi's points (grown by roi_scale) vote, while
  // refinement and verification use the whole map; with roi_fallback the whole image votes when the
  // roi gives no confident pose or a weak one (inlier ratio below roi_confirm_ratio). Nothing (std::nullopt) when no
  // confident pose is found. Throws std::logic_error before train(), std::invalid_argument on maps of the wrong type or
  // size, or a roi that does not overlap the image.
  std::optional<HeadPoseEstimate> estimate(const cv::Mat& vertices, const cv::Mat& normals,
                                           const cv::Rect& roi = {}) const;

  const HeadPoseEstimatorParams& params() const { return params_; }
  // Number of model samples that vote (after voxel sampling), 0 before train().
  std::size_t modelSampleCount() const;
  // Centre of the model's points in the model frame (what head_centre poses); throws before train().
  Eigen::Vector3f modelCentre() const;

 private:
  std::optional<HeadPoseEstimate> estimateIn(const cv::Mat& vertices, const cv::Mat& normals,
                                             const cv::Rect& roi) const;
  HeadPoseEstimatorParams params_;
  std::unique_ptr<head_pose::Model> model_;
};

}  // namespace marvis_tracking

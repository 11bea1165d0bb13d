// Projective point-to-plane ICP of KinectFusion (the dissertation's Eq. 3.5): the live
// vertices, coarse to fine, are associated by projection with the model's ray-cast view
// (rendered at a reference pose), pairs farther than 10 mm or with normals more than 20 deg
// apart are rejected, and the 6x6 normal equations are solved by Cholesky. Failure is
// reported, not hidden: an unsolvable or degenerate system, too few inliers, or a residual
// that is too large.
#pragma once

#include "marvis_tracking/depth_preprocessing.hpp"
#include "marvis_tracking/tsdf_volume.hpp"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace marvis_tracking {

struct IcpParams {
  std::vector<int> iterations{10, 5, 4};  // per pyramid level, finest first (as KinectFusion)
  float max_distance = 0.010f;            // pair rejection, metres
  float max_angle_deg = 20.f;             // pair rejection, normal angle
  int min_inliers = 300;                  // at the finest level
  float min_inlier_ratio = 0.25f;         // inliers / live vertices on the model, not in front of it (finest level)
  // Point-to-plane RMS (metres) above which it failed: the filtered depth's noise is about
  // 0.5 mm at 0.75 m, a head converged 10 deg off its pose about 2.5 mm.
  float max_rms = 0.002f;
  // Smallest eigenvalue of the normalised 6x6 system (rotations about the points' centroid
  // scaled by a 10 cm lever, so that every unknown is in metres) below which the motion is
  // not determined: a plane, a sphere or a cylinder.
  float min_eigenvalue = 2e-5f;
  float convergence = 1e-5f;  // stop when the update moves points less (metres)
};

// One level's pixels that hold a vertex and a normal, row by row: ICP's passes read these
// instead of scanning the whole map for them (the head fills a tenth of the image).
struct LivePoints {
  std::vector<cv::Vec3f> vertices, normals;
  std::vector<int> row_start;  // row v's points: [row_start[v], row_start[v + 1])
};
// Collects `out` from a level's maps (CV_32FC3) within `area` (no pixel outside it holds a
// vertex; empty: none does), reusing its memory.
void collectLivePoints(const cv::Mat& vertices, const cv::Mat& normals, const cv::Rect& area, LivePoints& out);

// Live frame at every pyramid level (level 0 full resolution): CV_32FC3 camera-frame
// vertices and normals, NaN where undefined, and the points that have both.
struct LiveFrame {
  std::vector<cv::Mat> vertices, normals;
  std::vector<LivePoints> points;  // per level, from the maps (makeLiveFrame fills them)
  int validFinest() const;         // points with a vertex and a normal at level 0
};

// Builds the live pyramid from a filtered depth map (CV_32FC1 metres): depth pyramid,
// vertex maps, covariance normals.
LiveFrame makeLiveFrame(const cv::Mat& depth_m, const PinholeCameraf& K, int levels = 3);
// The same into `frame`'s maps, reusing their memory: a tracker's frames are all one size, and
// fresh maps (10 MB a frame) cost page faults every frame.
void makeLiveFrame(const cv::Mat& depth_m, const PinholeCameraf& K, int levels, LiveFrame& frame);

struct IcpResult {
  bool ok = false;
  std::string failure;  // why not, when !ok
  Eigen::Isometry3f camera_from_model = Eigen::Isometry3f::Identity();
  int inliers = 0, live_points = 0;
  int model_points = 0;      // live points landing on the model's view
  int occluding_points = 0;  // ... of them in front of its surface (a hand): not counted against it
  float rms = 0;             // point-to-plane RMS of the inliers, metres
  float min_eigenvalue = 0;
  int iterations = 0;
};

// Aligns the live frame to `reference`, the model seen at camera_from_model_ref (its
// vertices and normals in the camera frame, full resolution, intrinsics K of level 0),
// starting from the guess camera_from_model_guess.
IcpResult alignToModel(const LiveFrame& live, const ModelView& reference, const PinholeCameraf& K,
                       const Eigen::Isometry3f& camera_from_model_ref, const Eigen::Isometry3f& camera_from_model_guess,
                       const IcpParams& params = {});

// |(v - q) . n| per live pixel against the model view at the same pixel (both in the camera
// frame, at the estimated pose): CV_32FC1 metres, NaN where either is missing. For showing
// where the live surface departs from the model (rviz colours the live cloud by it).
cv::Mat pointToPlaneResiduals(const cv::Mat& live_vertices, const ModelView& view);

}  // namespace marvis_tracking

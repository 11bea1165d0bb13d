// The tracker of the dissertation's chapter 3, ROS-free: KinectFusion reconstruction of the patient's head
// (ICP against the model's ray-cast view, then integration), a frozen model during live
// tracking, and Algorithm 1's recovery generalised: when ICP fails, the head-pose estimator
// registers the live frame to the model globally and ICP restarts from there; when the head
// has left the view, the same estimator relocalizes it as soon as it is back.
//
// States: RECONSTRUCTING -> (finishReconstruction, or automatically once the views span
// enough yaw) -> TRACKING <-> LOST. A loss during reconstruction returns to reconstructing.
#pragma once

#include "marvis_tracking/head_pose_estimator.hpp"
#include "marvis_tracking/icp.hpp"
#include "marvis_tracking/marching_cubes.hpp"
#include "marvis_tracking/tsdf_volume.hpp"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <memory>
#include <string>

namespace marvis_tracking {

enum class TrackingState { Reconstructing, Tracking, Lost };
const char* toString(TrackingState state);

struct KinfuParams {
  TsdfParams tsdf;
  IcpParams icp;
  HeadPoseEstimatorParams head_pose;
  int pyramid_levels = 3;
  float z_min = 0.2f, z_max = 1.3f;  // ray-cast depth range, metres
  int min_start_points = 2000;       // valid head pixels needed to start the model
  float head_centre_depth = 0.07f;   // model origin behind the first frame's face centroid, m
  // The neck and shoulders do not turn with the head: fused, they blur the model's lower edge
  // and pull ICP. Nothing lower along the head's up axis than this below the first frame's
  // lowest head points (their 2nd percentile: the segmentation's head box ends at the chin
  // there) is fused; the cut turns with the head. < 0: no cut.
  float neck_cut_m = 0.0f;
  // Nothing within this many pixels of a silhouette or of a depth jump of fuse_edge_jump_m is
  // fused (eraseAtEdges): the sensor widens silhouettes, and the pixels it adds would inflate
  // the model where the head is seen edge-on (in a scan, the back and the top); other views
  // see those parts face-on. ICP still gets every pixel. 0: fuse them all.
  int fuse_edge_margin_px = 2;
  float fuse_edge_jump_m = 0.02f;
  // Automatic end of reconstruction: after at least min frames, once the integrated views
  // span this much yaw about the head (0 disables; the service ends it then).
  int auto_finish_min_frames = 150;
  float auto_finish_yaw_span_deg = 0.f;
  int auto_finish_after_frames = 0;  // ... or after this many integrated frames (0: never)
  float rms_jump_factor = 3.f;       // ICP failed when its RMS exceeds this x the recent RMS ...
  float rms_jump_floor = 0.0015f;    // ... and this (metres)
  // ICP failed when it moved the pose from its guess by more than this in one frame: a head
  // does not turn 20 deg or move 10 cm in 33 ms, but ICP on a head at the image's edge can
  // slide 40 deg along it with a small residual. 0 disables either.
  float max_icp_step_deg = 20.f;
  float max_icp_step_m = 0.10f;
  bool recovery = true;     // head-pose recovery and relocalization when tracking
  int view_margin_px = 40;  // model view cast around the live depth's bounds (-1: whole image)
  // Model rays are marched from this far in front of the nearest depth that the live frame or
  // the last view saw nearby (within ray_reach_px) to this far behind the farthest, and not
  // cast where neither saw anything: the head moves millimetres per frame, so the empty space
  // in front of it and behind it need not be marched.
  float ray_margin = 0.05f;
  float ray_margin_seen = 0.006f;  // where the live frame has depth: the view's pose fused it
  int ray_reach_px = 8;
  // Once reconstruction has ended (the model is frozen), the model view is splatted from the
  // mesh's vertices (surface_splatting.hpp) instead of ray cast from the TSDF.
  bool splat_frozen_model = true;
  // A pose of the frozen model counts as tracked only while this share of the model's surface
  // that faces the camera projects into the image. With a head half out of view ICP fits the
  // visible part with a small residual but can slide along it; the pose is then not published
  // (LOST) while ICP goes on following the head, until enough of it is back. 0 disables.
  float min_visible_model_share = 0.7f;
  // ... and only while this share of the model's camera-facing surface in the image has depth
  // at it (within model_support_tolerance, model_support.hpp). Surface hidden behind nearer
  // depth (a hand) counts neither way while tracked, and for the model when relocalising, so
  // that a hand before the face does not keep the head lost. ICP's inliers count live points
  // on the model, which a wrong pose can find on a shoulder or a chair back; the model's own
  // surface seen through empty space cannot. Given the camera's whole depth (process's
  // camera_depth_m), surface is contradicted only where the camera saw beyond it: where it
  // has no depth the segmentation removed it or nothing came back (a hand nearer than the
  // sensor's range, a dark or grazing patch). Without it, no depth counts against. 0 disables.
  float min_model_support = 0.5f;
  float model_support_tolerance = 0.015f;  // metres
  // After a loss, the frozen model is tracked again only by a well-determined fit: the smallest
  // eigenvalue of ICP's normalised system (icp.hpp) at least this. A head coming back into
  // view is fitted at first onto what enters before it, a shoulder or the chair back, with a
  // small residual, 80 % support and 0.001-0.002 here, against 0.011-0.02 for the head itself
  // on the recordings. Such a fit leaves the pose where it was lost. 0 disables.
  float min_reacquire_eigenvalue = 0.005f;
};

struct StageTimes {
  double maps_ms = 0, icp_ms = 0, integrate_ms = 0, raycast_ms = 0, recovery_ms = 0, mesh_ms = 0;
  double total() const { return maps_ms + icp_ms + integrate_ms + raycast_ms + recovery_ms; }
};

struct FrameReport {
  TrackingState state = TrackingState::Reconstructing;
  bool tracked = false;      // a pose was estimated for this frame
  bool recovered = false;    // ... after ICP failed, through the head-pose estimator
  bool relocalized = false;  // ... after the head had been lost
  bool integrated = false;
  float visible_model_share = 1.f;  // of the frozen model's camera-facing surface, in the image
  float model_support = 1.f;        // ... of that, the share with depth at it (see min_model_support)
  IcpResult icp;
  std::string message;  // why not tracked, or what happened
  StageTimes times;
};

// Depth range per pixel (CV_32FC2) for the model's rays, cast at the pose the live frame was
// just fused at: near the live depth (less margin_seen) where it has depth, else near what the
// live frame or the last view shows within `reach` px (+-margin); 0 (skip) where neither does.
cv::Mat rayRanges(const cv::Mat& live, const cv::Mat& last_view, int reach, float margin, float margin_seen);

class KinfuTracker {
 public:
  KinfuTracker(const KinfuParams& params, const PinholeCameraf& K);

  // One filtered depth frame (CV_32FC1 metres, 0 = none, background cut; during
  // reconstruction restricted to the head) and, when available, the same before the
  // bilateral filter: KinectFusion fuses the raw depth (the TSDF's averaging removes the
  // noise without the filter's view-dependent blur); ICP uses the filtered depth.
  // camera_depth_m, when given: the camera's whole depth image before segmentation and the
  // background cut (CV_32FC1 metres, 0 or NaN = none), to judge a frozen model's fit by
  // (min_model_support). Throws std::invalid_argument on a wrong type or size.
  FrameReport process(const cv::Mat& depth_m, const cv::Mat& raw_depth_m = cv::Mat(),
                      const cv::Mat& camera_depth_m = cv::Mat());

  // Freezes the model, extracts its mesh and trains the head-pose estimator on it.
  // False (with a reason) when there is no model yet.
  bool finishReconstruction(std::string* why = nullptr);
  void reset();

  TrackingState state() const { return state_; }
  bool hasModel() const { return started_; }
  bool frozen() const { return frozen_; }
  const Eigen::Isometry3f& pose() const { return pose_; }  // camera_from_model of the last tracked frame
  const ModelView& modelView() const { return view_; }     // the model at pose()
  // Where the tracked head lies in the image: the model view's pixels at pose(), grown by
  // `margin` px; empty unless the frozen model is tracked. While tracking, segmentation keeps
  // only the depth there (trackedHeadRoi of the last frame): a body, a chair and the room need
  // no filtering, maps or ICP. Without a margin it follows the head's motion: 12 px and twice
  // the head centre's step in the image over the last two tracked frames (a head leaving the
  // view moves some 20 px a frame), at most 60; 40 px after a loss.
  cv::Rect trackedHeadRoi() const;
  cv::Rect trackedHeadRoi(int margin) const;
  const LiveFrame& liveFrame() const { return live_; }  // the last frame's live maps
  const TsdfVolume& volume() const { return volume_; }
  const TriangleMesh& mesh() const { return mesh_; }  // after finishReconstruction / loadModel
  const PinholeCameraf& intrinsics() const { return K_; }
  int integratedFrames() const { return integrated_frames_; }
  // The yaw (deg) between the most left- and right-turned views fused so far: reconstruction's
  // progress towards auto_finish_yaw_span_deg.
  float yawSpanDeg() const { return yaw_max_ >= yaw_min_ ? yaw_max_ - yaw_min_ : 0.f; }

  // prefix.tsdf (the field) and prefix.ply (its mesh). A loaded model is frozen and the
  // tracker starts LOST, relocalizing on the next frames. Throw std::runtime_error.
  void saveModel(const std::string& prefix) const;
  // A guess of the head's pose (e.g. where it was when the model was saved): the next
  // frame tries ICP from it before the head-pose estimator.
  void setPoseGuess(const Eigen::Isometry3f& camera_from_model);
  // New parameters while running (dynamic_reconfigure): ICP's gates, z_max, the automatic end
  // of reconstruction and recovery; the volume, pyramid and head-pose estimator stay as
  // constructed. Throws std::invalid_argument (the old ones stay) for gates that are not
  // positive, an angle over 90 deg or z_max not beyond z_min.
  void setRuntimeParams(const KinfuParams& params);
  static void checkRuntimeParams(const KinfuParams& params);  // what setRuntimeParams refuses
  const KinfuParams& params() const { return params_; }
  void loadModel(const std::string& prefix) { adoptModel(readModel(prefix)); }
  // The two halves of loadModel: reading (a field and its mesh; no camera needed, so a node
  // can read while it waits for its first frame) and taking the model up.
  struct SavedModel {
    TsdfVolume volume;
    TriangleMesh mesh;
  };
  static SavedModel readModel(const std::string& prefix);
  void adoptModel(SavedModel model);

 private:
  void start(const cv::Mat& depth_m, FrameReport& report);
  bool trackIcp(const LiveFrame& live, const ModelView& ref, const Eigen::Isometry3f& ref_pose,
                const Eigen::Isometry3f& guess, FrameReport& report);
  bool recoverWithHeadPose(const LiveFrame& live, FrameReport& report);
  bool reacquires(bool was_lost, const Eigen::Isometry3f& last_pose, float last_rms, FrameReport& report);
  // Pixels the head's centre moved between the last two tracked frames; -1 when unknown.
  float head_step_px_ = -1.f;
  void integrateAndView(const cv::Mat& depth_m, FrameReport& report);  // depth_m: what is fused
  const cv::Mat& fusedDepth(const cv::Mat& depth_m);
  void updateView(FrameReport& report);
  // The model seen at camera_from_model: splatted when frozen (and enabled), else ray cast,
  // within the ray ranges when `with_ray_ranges`.
  void modelViewAt(const Eigen::Isometry3f& camera_from_model, bool with_ray_ranges, ModelView& view) const;
  bool splatsModel() const;  // frozen, splatting enabled and a mesh to splat
  // Share of the frozen surface's camera-facing points that camera_from_model puts in the image.
  float visibleModelShare(const Eigen::Isometry3f& camera_from_model) const;
  // Share of the frozen surface's camera-facing points in the image that have depth at them:
  // of the camera's whole depth when it is given (where it has none, unknown), else of the
  // segmented depth (where it has none, against).
  float modelSupport(const Eigen::Isometry3f& camera_from_model, const cv::Mat& depth, const cv::Mat& camera_depth,
                     bool hidden_as_supported) const;
  void freeze();
  bool coversEnoughViews() const;

  KinfuParams params_;
  PinholeCameraf K_;
  TsdfVolume volume_;
  HeadPoseEstimator head_pose_;
  TrackingState state_ = TrackingState::Reconstructing;
  bool started_ = false, frozen_ = false;
  Eigen::Isometry3f pose_ = Eigen::Isometry3f::Identity();
  ModelView view_;
  LiveFrame live_;
  TriangleMesh mesh_;
  std::vector<Eigen::Vector3f> surface_points_, surface_normals_;  // the frozen mesh's, unit normals
  int integrated_frames_ = 0;
  float recent_rms_ = 0;
  float yaw_min_ = 1e9f, yaw_max_ = -1e9f;
  float fuse_min_up_m_ = -std::numeric_limits<float>::infinity();  // model z below which nothing is fused
  cv::Mat fused_;         // the depth fused, when edges or the neck cut take pixels off
  cv::Rect view_window_;  // where the last live depth was, grown by the margin
  cv::Mat ray_range_;     // where each model ray is marched (see rayRanges)
};

}  // namespace marvis_tracking

// Tracking accuracy against the recordings' ground truth. The camera is fixed and the head
// moves: a tracker estimates camera_from_est[i] (its model frame patient_head in the colour
// optical frame), the truth is camera_from_gt[i] (patient_head_gt). The model frame differs
// from the true head frame by an unknown constant rigid offset gt_from_est, so that
// camera_from_gt[i] ~ camera_from_est[i] * gt_from_est^-1.
#pragma once

#include "marvis_render/volume.hpp"
#include "marvis_sim/head_model.hpp"

#include <Eigen/Geometry>

#include <vector>

namespace marvis_sim {

using Poses = std::vector<Eigen::Isometry3d>;

// gt_from_est as the TUM RGB-D tools find it: Horn/Umeyama without scale on the camera
// positions in the head frames, head_gt_from_camera[i] ~ gt_from_est * head_est_from_camera[i].
// Frames with valid[i] == false are skipped (empty valid: all frames). Throws
// std::invalid_argument on unequal lengths or fewer than 3 valid frames. Only positions
// enter, so a head that barely rotates (camera positions nearly collinear) leaves the
// offset's rotation poorly determined, as in the TUM tools.
Eigen::Isometry3d alignHeadFrames(const Poses& camera_from_est, const Poses& camera_from_gt,
                                  const std::vector<bool>& valid = {});

// The same offset found from whole poses instead of positions: the rotation R minimising
// sum |R_gt_from_camera[i] - R * R_est_from_camera[i]|_F^2 (closed form: the polar factor of
// sum R_gt R_est^T), then the translation that best maps the camera positions with it.
// Well determined for any motion, also when the head barely moves, where the position-only
// alignment above is not (see positionSpreadMm). Same checks as alignHeadFrames.
Eigen::Isometry3d alignHeadFramesByPoses(const Poses& camera_from_est, const Poses& camera_from_gt,
                                         const std::vector<bool>& valid = {});

// The same offset fitted at the head instead of at the camera: the mean over frames of each
// frame's own offset gt_from_est[i] = camera_from_gt[i]^-1 * camera_from_est[i] (the rotation's
// chordal mean, then the mean of where the model's origin, the head's centre, lands). The two
// fits above place camera positions 0.75 m away, so each frame's rotation error moves them by
// its angle times that lever, and the fitted offset with them; here it moves the head's centre
// by nothing. Same checks as alignHeadFrames.
Eigen::Isometry3d alignHeadFramesAtHead(const Poses& camera_from_est, const Poses& camera_from_gt,
                                        const std::vector<bool>& valid = {});

// RMS spread (mm) of the estimate's camera positions in its head frame along their three
// principal axes, largest first: when the second is small (a few mm: positions nearly on a
// line) the position-only alignment cannot fix the rotation about that line.
Eigen::Vector3d positionSpreadMm(const Poses& camera_from_est, const std::vector<bool>& valid = {});

// RMS (mm) of the aligned camera-position residuals |p_gt[i] - gt_from_est * p_est[i]|, the
// positions being those of the camera in the head frames (the TUM absolute trajectory error).
double ateRmseMm(const Poses& camera_from_est, const Poses& camera_from_gt, const Eigen::Isometry3d& gt_from_est,
                 const std::vector<bool>& valid = {});

// RMS (degrees) of the angles of camera_from_gt[i] * gt_from_est * camera_from_est[i]^-1.
double rotationRmseDeg(const Poses& camera_from_est, const Poses& camera_from_gt, const Eigen::Isometry3d& gt_from_est,
                       const std::vector<bool>& valid = {});

// Per frame, the RMS distance (mm) between skin points p (head_gt frame) placed by the
// truth, camera_from_gt[i] * p, and by the estimate, camera_from_est[i] * gt_from_est^-1 * p:
// how far the overlay lands from the patient. Frames with valid[i] == false get NaN.
std::vector<double> overlayErrorsMm(const Poses& camera_from_est, const Poses& camera_from_gt,
                                    const Eigen::Isometry3d& gt_from_est,
                                    const std::vector<Eigen::Vector3d>& skin_points_head_gt,
                                    const std::vector<bool>& valid = {});

// RMS of the finite values (NaN: skipped); 0 when there are none.
double rmsOf(const std::vector<double>& values);
double medianOf(std::vector<double> values);  // of the finite values; NaN when there are none

// About `count` points (head frame, metres) of the skin that faces forward: rays cast at the
// head centre from directions spread evenly (Fibonacci) over the anterior half-sphere,
// keeping each first skin hit. Hits outside the scanned volume's extent are dropped: the
// jaw-and-chin proxy below a cut-off MRI (HeadAnatomy::inferior_extension_mm) and the air
// caps that close a cut scan are not anatomy. `scanned` is the volume the model was built
// from (only its geometry is used: size, origin, spacing, direction).
std::vector<Eigen::Vector3d> frontSkinPoints(const HeadModel& head, const marvis_render::Volume& scanned,
                                             int count = 3000);

// Distance of model surface points (head_gt frame, metres, with unit normals) to the true
// iso-surface, measured along each point's normal: the nearer of the first skin crossings
// found by HeadModel::intersect along +n and -n within max_distance_mm. This is the
// distance to the surface along the normal, which for a point near a smooth surface with a
// good normal equals the nearest distance; points with no crossing within range are counted
// as missed and left out of the RMS.
struct SurfaceError {
  double rms_mm = 0;
  double median_mm = 0;
  std::size_t measured = 0, missed = 0;
};
SurfaceError surfaceErrorMm(const HeadModel& head, const std::vector<Eigen::Vector3d>& points_head_gt,
                            const std::vector<Eigen::Vector3d>& normals_head_gt, double max_distance_mm = 20.0);

}  // namespace marvis_sim

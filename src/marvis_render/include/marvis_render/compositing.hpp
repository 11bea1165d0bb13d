// Focus + context compositing of the volume render over the camera image (the seed's
// section 4.3-4.4): the default blend of Eq. 4.8-4.9 with Contextual
// Anatomic Mimesis and smooth contours, the two visible-background techniques of Algorithm 3,
// and occlusion by whatever the live depth shows in front of the reference model (a hand, an
// instrument). ROS-free; the Compositor nodelet adapts topics and parameters.
//
// Every image is the rectified camera's, of one size: the colour image, the volume render as
// the renderer publishes it (straight colour as shown, alpha), the reference model's depth at
// the live pose and the live depth (both of one depth frame), the background captured before
// the patient sat down.
#pragma once

#include "marvis_msgs/pinhole_camera.h"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <optional>
#include <string>

namespace marvis_render {

enum class Technique { Blend, Cam, SmoothContours, VisibleBackgroundCt, VisibleBackgroundMri };
// "blend", "cam", "smooth_contours", "visible_background_ct", "visible_background_mri";
// throws std::invalid_argument naming the choices on anything else.
Technique techniqueFromName(const std::string& name);
const char* techniqueName(Technique t);

// The rectified images' camera (back-projection for CAM) is the one model,
// marvis::PinholeCamera (marvis_msgs/pinhole_camera.h).
using marvis::PinholeCamera;

// Contextual Anatomic Mimesis (Bichlmeier 2007): the real image's weight grows with the skin's
// curvature (wrinkles and the nose stay real), with a grazing angle of incidence, and with the
// distance from the focus point.
struct CamParams {
  // The focus point in the camera frame (m); without one, the skin point on the line of sight
  // (the principal point's ray).
  std::optional<Eigen::Vector3d> focus;
  double radius_m = 0.08;            // beyond it the real image alone
  double falloff_exponent = 2.0;     // alpha_distFalloff = (distance / radius)^exponent
  double curvature_scale_m = 0.005;  // alpha from curvature = curvature (1/m) * scale: a 5 mm radius is opaque
  double incidence_weight = 0.4;     // plus weight * (1 - |cos(angle of incidence)|)
  int normal_step_px = 2;            // normals and curvature from differences over this many pixels
};

// Smooth contours (section 4.3.2): the volume image's grey binarized at `threshold`, its Sobel
// edges blurred `order` times by a two-pass (separable) Gaussian of `sigma_px`, scaled so that a
// straight contour peaks at 1: alpha_smoothContours.
struct SmoothContourParams {
  double threshold = 0.1;  // t_b
  int order = 3;           // n
  double sigma_px = 3.0;
  double w_c = 2.0;           // 0: the contours rendered; large: smoothed away
  bool with_falloff = false;  // add CAM's distance falloff (the seed's Figure 4.6)
};

// Visible background (Algorithm 3): inside the subtraction mask the background shows through.
struct VisibleBackgroundParams {
  double w_gray_level = 0.5;  // CT: volume grey below it is blended with the background
  int dilate_px = 4;          // D_ref (and the MRI mask) dilated on their contours by this much
};

// Where the live depth lies in front of the reference model (where the model has no depth: of
// the volume drawn there) by more than the margin (plus
// three times the Kinect's noise at that depth), the real image wins. The mask is opened
// (depth speckle), closed (holes in the occluder's depth), components smaller than
// min_area_px dropped, then grown by grow_px (the colour image's edge of the occluder: with
// the mask placed at the colour image's instant, 1 px gave IoU 0.914 / 0.906 on the two heads'
// `occlusion` in bench-compositing, 2 px 0.897 / 0.888 with fewer hand pixels left to the volume).
struct OcclusionParams {
  bool enabled = true;
  double margin_m = 0.015;
  int open_px = 1;
  int close_px = 3;
  int min_area_px = 40;
  int grow_px = 1;
};

struct CompositingParams {
  Technique technique = Technique::Blend;
  CamParams cam;
  SmoothContourParams contours;
  VisibleBackgroundParams background;
  OcclusionParams occlusion;
};

struct CompositingFrame {
  cv::Mat colour;           // CV_8UC3 RGB, required
  cv::Mat volume;           // CV_8UC4 RGBA, straight colour as shown; empty: no volume this frame
  cv::Mat volume_depth;     // CV_32FC1 m (0 / NaN: none); CAM's surface where the model has none
  cv::Mat reference_depth;  // CV_32FC1 m (0 / NaN: none); empty: no occlusion, no CAM normals
  cv::Mat live_depth;       // CV_32FC1 m or CV_16UC1 mm; empty: no occlusion
  // Optional: the next depth frame (after the colour image's instant) and its model depth;
  // the occluder is then placed at live_weight between the two (interpolateMasks).
  cv::Mat live_depth_after, reference_depth_after;
  double live_weight = 0;
  cv::Mat background;   // CV_8UC3 RGB; the visible-background techniques need it
  cv::Mat subtraction;  // CV_8UC1 (non-zero: set): VB-MRI's clipped-model mask
};

struct CompositingResult {
  cv::Mat image;                         // CV_8UC3 RGB
  cv::Mat occlusion;                     // CV_8UC1, 255 where an occluder in front of the model shows the real image
  cv::Mat beta;                          // CV_32FC1, the real image's weight of Eq. 4.8 (blend, CAM, smooth contours)
  std::optional<Eigen::Vector3d> focus;  // CAM's focus point used (camera frame, m)
};

// The parts of Eq. 4.9, exposed for tests and rviz. Each returns CV_32FC1 in [0, 1].
// Smooth contours of a CV_8UC4 volume image.
cv::Mat smoothContourAlpha(const cv::Mat& volume_rgba8, const SmoothContourParams& p);
// Curvature (1/m) of the surface a CV_32FC1 depth image shows (0 where it cannot be told).
cv::Mat surfaceCurvature(const cv::Mat& depth_m, const PinholeCamera& camera, int step_px);
// The live depth's occluders in front of the reference depth, cleaned (CV_8UC1 0 / 255).
cv::Mat occluderMask(const cv::Mat& reference_depth_m, const cv::Mat& live_depth, const OcclusionParams& p);
// The occluder mask at an instant between two masks (of the depth frames before and after the
// colour image: a moving hand is seen by the colour camera where it was in neither): the
// nearer one moved by its share (weight w, 0: `before`, 1: `after`) of the motion between
// them. With `region` (CV_8UC1, where an occluder can be told: the model), the result stays
// inside it, and at its edge an occluder both masks hold stays.
cv::Mat interpolateMasks(const cv::Mat& before, const cv::Mat& after, double w, const cv::Mat& region = cv::Mat());
// D_ref with its holes at the contours filled from within dilate_px (the seed's dilation "on
// its contours": the model's own depths are kept).
cv::Mat dilateOnContours(const cv::Mat& depth_m, int dilate_px);

// Composites one frame. Throws std::invalid_argument, saying what is wrong, on a missing colour
// image, a wrong type or size, or a visible-background technique without a background (VB-MRI:
// or without its subtraction mask).
class Compositor {
 public:
  void compose(const CompositingFrame& frame, const PinholeCamera& camera, const CompositingParams& params,
               CompositingResult& out);

 private:
  // The work on the part of the image that can change (cropped inputs, shifted camera).
  void composeRegion(const CompositingFrame& frame, const PinholeCamera& camera, const CompositingParams& params,
                     CompositingResult& out);
  cv::Mat grey_;  // scratch, kept between frames
  CompositingResult region_;
};

// The background image captured before the patient sits down: the mean of `frames` colour
// images (sensor noise averaged away). add() throws std::invalid_argument on an image of
// another type or size than the first.
class BackgroundAverager {
 public:
  explicit BackgroundAverager(int frames) : frames_(frames) {}
  void add(const cv::Mat& rgb8);
  bool done() const { return count_ >= frames_; }
  int count() const { return count_; }
  cv::Mat mean() const;  // CV_8UC3; empty before the first image

 private:
  int frames_, count_ = 0;
  cv::Mat sum_;  // CV_32FC3
};

}  // namespace marvis_render

// Face segmentation and pre-processing of every frame (the dissertation's section 3.1): Viola-Jones on the
// colour image, the face rectangle mapped to the registered depth, the depth restricted to
// the head while the reference model is built, the background cut and the bilateral filter.
// The filter runs only over the rectangle that still holds depth after the cut, which is
// what keeps it cheap (the head is a fifth of the image).
//
// So that no single detector can keep reconstruction from starting, the head can also be
// seeded without a face: by a point the user gives (rviz's clicked point), or, after some
// frames without a face, by the nearest head-sized blob in the depth within the Z cut.
#pragma once

#include "marvis_tracking/depth_preprocessing.hpp"
#include "marvis_tracking/face_detector.hpp"

#include <opencv2/core.hpp>

#include <optional>

namespace marvis_tracking {

// The head found in depth alone: a connected region of depth (split at jumps) whose top part
// is head-sized at its depth; below it may continue into a wider body.
struct HeadBlobParams {
  float min_width = 0.12f;  // head width at its widest, metres
  float max_width = 0.25f;
  float min_height = 0.10f;  // head part from the region's top, metres ...
  float max_height = 0.30f;  // ... ending where the region widens beyond max_width
  float depth_jump = 0.03f;  // neighbouring pixels this far apart in depth are not connected
  int step = 4;              // the search runs on every step-th pixel (it needs only the outline)
  float margin = 0.15f;      // the head box is grown by this fraction per side (the head moves)
};

// Where a head region came from.
enum class HeadSource { None, FaceDetector, DepthBlob, UserPoint };
const char* toString(HeadSource source);

// A head region in depth pixels and the depth it lies at (median, metres).
struct HeadRegion {
  cv::Rect roi;
  float z = 0;
};

// The nearest head-sized blob in depth_m (CV_32FC1 metres, 0 = none, already cut), fx in
// depth pixels; nothing when no region qualifies.
std::optional<HeadRegion> findHeadBlob(const cv::Mat& depth_m, float fx, const HeadBlobParams& params = {});

// The head around a given pixel: the connected depth region holding it (or the nearest valid
// pixel within a few pixels), within a head-sized square (max_height) centred on it.
std::optional<HeadRegion> headRegionAt(const cv::Mat& depth_m, cv::Point seed, float fx,
                                       const HeadBlobParams& params = {});

struct FaceSegmentationParams {
  FaceDetectorParams detector;
  HeadBlobParams blob;
  BilateralParams bilateral;
  float z_max = 1.3f;  // background cut, metres
  // The head around a face rectangle, in face widths / heights and metres of depth.
  float head_width = 1.8f;  // head box width
  float head_above = 0.7f;  // head box above the face's top
  // ... and below its bottom: negative, the box ends above it. Viola-Jones' box reaches the
  // chin, where the neck shows beside and below the jaw; the neck bends as the head turns and
  // the shoulders turn less, so that fused into the model they pull ICP toward the body's
  // motion. Scan ATE over 3 s of headsq with a body: 61 mm at 0.6, 2.6 mm at 0, 1.2 mm at
  // -0.1 (1.1 mm without a body); -0.1 leaves out the chin's lowest 2 cm.
  float head_below = -0.1f;
  float depth_in_front = 0.10f;  // accepted depth before the face's median depth
  float depth_behind = 0.20f;    // ... and behind it
  int keep_face_frames = 300;    // reuse the last face for this many frames without one (a
                                 // scan turns the face beyond Viola-Jones' reach for seconds)
  // While restricting to the head with no face yet (or none for keep_face_frames), the
  // nearest head-sized depth blob seeds the head after this many frames (-1: never).
  int blob_after_frames = 30;
  float focal_px = 525.f;  // depth camera focal length in depth pixels (head sizes)
};

// The head box around a face rectangle (both in depth pixels), clipped to the image.
cv::Rect headBoxOfFace(const cv::Rect& face, const FaceSegmentationParams& params, cv::Size image);

struct SegmentedDepth {
  cv::Mat depth_m;                            // CV_32FC1 metres, filtered; 0 = none
  cv::Mat raw_m;                              // the same pixels before the filter (for fusion and ICP's finest level)
  std::optional<cv::Rect> face;               // in depth pixels (this frame's or a recent one)
  bool face_detected = false;                 // found in this frame
  cv::Rect head_roi;                          // depth pixels kept when restricted (else the valid depth's bounds)
  HeadSource head_source = HeadSource::None;  // what placed head_roi when restricted
  double detect_ms = 0, filter_ms = 0;
};

class FaceSegmenter {
 public:
  explicit FaceSegmenter(const FaceSegmentationParams& params = {});

  // colour: 8-bit RGB (or BGR when is_bgr, or grey); depth: CV_16UC1 millimetres or CV_32FC1
  // metres (NaN = none), registered to colour (sizes may differ by a scale). With
  // restrict_to_head the depth outside the head (face box grown, depth band) is removed;
  // without a face then, nothing is kept. Without detect_face the face is not searched for
  // in this frame and the last one stands (a tracker that holds the head needs it only as a
  // hint for relocalisation, not every frame). Throws std::invalid_argument on bad input.
  // keep_only (depth pixels), when not empty and not restricting to the head: the depth
  // outside it is removed too (the tracker's trackedHeadRoi while it holds the head).
  SegmentedDepth process(const cv::Mat& colour, const cv::Mat& depth, bool restrict_to_head, bool is_bgr = false,
                         bool detect_face = true, const cv::Rect& keep_only = cv::Rect());

  // A point on the head given by the user, in depth pixels: while it is set, the head is the
  // depth region around it (followed from frame to frame), before any face. Cleared by
  // clearUserPoint, reset, or when no depth is left near it.
  void setUserPoint(cv::Point2f depth_px);
  void clearUserPoint() { user_point_.reset(); }
  bool hasUserPoint() const { return user_point_.has_value(); }
  void setFocalLength(float fx_depth_px);

  void reset();
  const FaceSegmentationParams& params() const { return params_; }
  // New parameters while running (dynamic_reconfigure): all but the detector's, which the
  // constructor loaded, and the focal length, which setFocalLength keeps. Throws
  // std::invalid_argument (the old ones stay) for the values the constructor refuses.
  void setParams(const FaceSegmentationParams& params);
  FaceDetector& detector() { return detector_; }

 private:
  // The head box and depth from the face rectangle (depth pixels); nothing without depth.
  std::optional<HeadRegion> headFromFace(const cv::Mat& metres, const cv::Rect& face) const;
  // Where the head lies when restricting, and what says so.
  std::optional<HeadRegion> headRegion(const cv::Mat& metres, const std::optional<cv::Rect>& face, HeadSource& source);

  FaceSegmentationParams params_;
  FaceDetector detector_;
  std::optional<cv::Rect> last_face_;      // colour pixels
  int frames_without_face_ = 0;            // since last_face_ was found
  int frames_since_detection_ = 0;         // frames since any face was found, searched or not
  std::optional<cv::Point2f> user_point_;  // depth pixels
};

// Median of the valid depth in the middle half of `rect` (0 when none).
float medianDepth(const cv::Mat& depth_m, const cv::Rect& rect);

}  // namespace marvis_tracking

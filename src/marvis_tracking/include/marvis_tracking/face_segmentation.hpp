// Face segmentation and pre-processing of every frame (SPEC section 2): Viola-Jones on the
// colour image, the face rectangle mapped to the registered depth, the depth restricted to
// the head while the reference model is built, the background cut and the bilateral filter.
// The filter runs only over the rectangle that still holds depth after the cut, which is
// what keeps it cheap (the head is a fifth of the image).
#pragma once

#include "marvis_tracking/depth_preprocessing.hpp"
#include "marvis_tracking/face_detector.hpp"

#include <opencv2/core.hpp>

#include <optional>

namespace marvis_tracking {

struct FaceSegmentationParams {
  FaceDetectorParams detector;
  BilateralParams bilateral;
  float z_max = 1.3f;            // background cut, metres
  // The head around a face rectangle, in face widths / heights and metres of depth.
  float head_width = 1.8f;       // head box width
  float head_above = 0.7f;       // head box above the face's top
  float head_below = 0.6f;       // ... and below its bottom (chin, jaw)
  float depth_in_front = 0.10f;  // accepted depth before the face's median depth
  float depth_behind = 0.20f;    // ... and behind it
  int keep_face_frames = 300;    // reuse the last face for this many frames without one (a
                                 // scan turns the face beyond Viola-Jones' reach for seconds)
};

struct SegmentedDepth {
  cv::Mat depth_m;                // CV_32FC1 metres, filtered; 0 = none
  cv::Mat raw_m;                  // the same pixels before the filter (for fusion and ICP's finest level)
  std::optional<cv::Rect> face;   // in depth pixels (this frame's or a recent one)
  bool face_detected = false;     // found in this frame
  cv::Rect head_roi;              // depth pixels kept when restricted (else the valid depth's bounds)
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
  SegmentedDepth process(const cv::Mat& colour, const cv::Mat& depth, bool restrict_to_head, bool is_bgr = false,
                         bool detect_face = true);

  void reset();
  const FaceSegmentationParams& params() const { return params_; }

 private:
  FaceSegmentationParams params_;
  FaceDetector detector_;
  std::optional<cv::Rect> last_face_;  // colour pixels
  int frames_without_face_ = 0;
};

// Median of the valid depth in the middle half of `rect` (0 when none).
float medianDepth(const cv::Mat& depth_m, const cv::Rect& rect);

}  // namespace marvis_tracking

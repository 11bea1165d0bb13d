// Viola-Jones face detection (OpenCV cascades), kept cheap: the image is downscaled and,
// once a face was found, only a window around the last face is searched.
//
// Robust to the room's light: the Haar cascade on the histogram-equalised image (the seed's
// detector) is tried first; when it finds nothing, fallback stages follow (see
// FaceDetectorParams::fallbacks), e.g. Haar's alt2 cascade on a locally contrast-normalised
// image (each pixel's distance from its neighbourhood's mean in units of its standard
// deviation), which keeps a face visible in one strong window's light (bench_recordings
// measures each choice under five real environments).
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/objdetect.hpp>

#include <optional>
#include <string>
#include <vector>

namespace marvis_tracking {

// How the grey image is prepared for a cascade.
enum class Contrast {
  None,
  EqualizeHist,    // global histogram equalisation (of the searched window)
  LocalNormalize,  // (grey - local mean) / local standard deviation, Gaussian neighbourhood
};
const char* toString(Contrast contrast);

struct DetectorStage {
  std::string cascade_path;
  Contrast contrast = Contrast::LocalNormalize;
  int min_neighbors = 4;  // cascade grouping threshold of this stage
};

struct FaceDetectorParams {
  std::string cascade_path = "/usr/share/opencv4/haarcascades/haarcascade_frontalface_default.xml";
  Contrast contrast = Contrast::EqualizeHist;  // for cascade_path
  // Tried in turn, on the same window, when the stages before found nothing: alt2 on the
  // locally normalised image (a dark or side-lit face), then the default cascade on the
  // plain grey with a lower grouping threshold (an over-exposed face, whose bright half
  // equalisation would flatten).
  std::vector<DetectorStage> fallbacks = {
      {"/usr/share/opencv4/haarcascades/haarcascade_frontalface_alt2.xml", Contrast::LocalNormalize, 4},
      {"/usr/share/opencv4/haarcascades/haarcascade_frontalface_default.xml", Contrast::None, 2}};
  double normalize_sigma = 8.0;  // LocalNormalize's neighbourhood, pixels of the downscaled image
  double downscale = 0.5;        // detection runs on the image scaled by this factor
  double scale_factor = 1.1;     // cascade pyramid step
  int min_neighbors = 4;         // cascade grouping threshold (of cascade_path)
  int min_face_px = 40;          // smallest face side in full-resolution pixels
  double search_margin = 0.5;    // search window = last face grown by this fraction per side
  // Near the last face only faces of 1/size_range to size_range times its side are searched;
  // size_range_followed while the head is tracked and the face was found in the frame before
  // (it changes size by a few per cent between frames; the cascade's smallest scales are most
  // of the search's cost). Not while the model is built: the turning head's boxes then
  // change size quickly, and the head region follows the box.
  double size_range = 1.6;
  double size_range_followed = 1.25;
  // ... and the search window grows the last face by this fraction per side (a tracked face
  // moves a few pixels between frames; a miss goes back to search_margin).
  double search_margin_followed = 0.25;
  // While the last face is missed (a profile view while scanning), the whole image is
  // searched only every full_search_period-th frame, for up to forget_after frames.
  int full_search_period = 5;
  int forget_after = 60;
};

class FaceDetector {
 public:
  // Throws std::runtime_error with the path when a cascade cannot be loaded.
  explicit FaceDetector(const FaceDetectorParams& params = {});

  // Returns the best-supported face in full-resolution pixel coordinates, or nothing.
  // Accepts 8-bit grey, RGB or BGR images (is_bgr tells the channel order). A non-empty
  // search_region limits the whole-image searches to it (e.g. where depth lies in front of
  // the background cut); the search near the last face is unaffected. head_tracked: the
  // tracker holds the head (see size_range_followed).
  std::optional<cv::Rect> detect(const cv::Mat& image, bool is_bgr = false, const cv::Rect& search_region = cv::Rect(),
                                 bool head_tracked = false);

  // Forget the last face, so that the next call searches the whole image.
  void reset() {
    last_face_.reset();
    misses_ = 0;
  }

  // The stage that found the last face: 0 the first cascade, 1.. the fallbacks.
  int lastStage() const { return last_stage_; }
  const FaceDetectorParams& params() const { return params_; }

 private:
  struct Stage {
    cv::CascadeClassifier cascade;
    Contrast contrast;
    int min_neighbors;
  };
  // Faces with sides in [min_side, max_side] full-resolution pixels (0: no upper bound),
  // trying up to stage_count stages from `first_stage` on.
  std::optional<cv::Rect> detectIn(const cv::Mat& grey, const cv::Rect& window, int min_side, int max_side,
                                   std::size_t first_stage, std::size_t stage_count);
  cv::Mat prepared(const cv::Mat& small, Contrast contrast) const;

  FaceDetectorParams params_;
  std::vector<Stage> stages_;
  std::optional<cv::Rect> last_face_;  // the last face found
  int last_stage_ = 0;                 // ... and the stage that found it
  int misses_ = 0;                     // frames since it was found
};

}  // namespace marvis_tracking

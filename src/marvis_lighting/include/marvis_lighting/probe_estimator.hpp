// One light-probe image in, SH lighting out: ball detection (or a fixed circle), crop,
// checks for unusable images, estimation, optional temporal smoothing and the dominant
// light. ROS-free, so that the nodelet only adapts topics and tf to it.
#pragma once

#include "marvis_lighting/ball_detector.hpp"
#include "marvis_lighting/hdr_bracket.hpp"
#include "marvis_lighting/light_probe.hpp"
#include "marvis_lighting/perspective_probe.hpp"

#include <optional>
#include <string>
#include <vector>

namespace marvis_lighting {

struct ProbeEstimatorParams {
  int w = 128;  // crop size
  ProbeMapping mapping = ProbeMapping::kMirrorBall;
  double gamma = 2.2;                // inverse gamma, unless a response curve is given
  std::string response_curve;        // file of 256 values (or R G B triples), 8-bit -> linear
  int bracket_size = 0;              // frames an exposure bracket must have (0: any, at least 2)
  std::optional<Circle> fixed_ball;  // skip detection when the ball does not move
  // The probe camera's intrinsics: tables follow its rays to the ball (a perspective view);
  // without them the ball is taken as seen from afar (orthographic), which a ball at a few
  // times its radius is not. The table is rebuilt when the ball moves by more than
  // `retable_px` (centre or radius).
  std::optional<PinholeCamera> camera;
  double retable_px = 0.25;
  double smoothing = 0.0;         // 0 = none; else weight of the previous estimate (0..1)
  double max_saturated = 0.9;     // refuse a probe with more than this share at 255
  double min_mean = 2.0 / 255.0;  // refuse a probe darker than this (linear mean)
};

struct ProbeEstimate {
  ShCoefficients sh;  // in the probe camera's optical frame
  DominantLight light;
  Circle ball;                        // for a bracket, the frames' mean
  std::vector<Circle> bracket_balls;  // for a bracket, where each frame showed the ball
};

class ProbeEstimator {
 public:
  explicit ProbeEstimator(const ProbeEstimatorParams& params);

  // Estimate from an 8-bit RGB image; on failure, nothing, and `why` says what is wrong.
  std::optional<ProbeEstimate> update(const cv::Mat& rgb, std::string& why);
  // Estimate from an exposure bracket (8-bit RGB frames and their exposure times): the ball is
  // found in the longest exposure and followed into each shorter one by the reflections they
  // share, the frames are merged into radiance with the response curve, then projected. Refused, with `why`, when
  // the bracket is malformed or has a frame missing, or when even its shortest exposure is
  // saturated or its longest too dark.
  std::optional<ProbeEstimate> updateBracket(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures,
                                             std::string& why);
  // The camera's response: brackets are merged with it, single images linearised with its grey
  // (inverse gamma, or the params' file, until set).
  void setResponse(const ResponseCurve& response);
  const ResponseCurve& response() const { return response_; }
  // Forget the smoothing history and the tracked ball.
  void reset();
  // The table for a ball at `ball` (the perspective one when the camera is known).
  const ProbeTable& tableFor(const Circle& ball);

  const ProbeEstimatorParams& params() const { return params_; }

 private:
  ProbeEstimatorParams params_;
  ProbeTable table_;
  std::optional<Circle> table_ball_;  // the ball a perspective table_ was built for
  ResponseCurve response_;
  Linearisation linearisation_;  // the grey of response_
  BallDetector detector_;
  std::optional<ShCoefficients> smoothed_;

  // Saturated share and mean linear value of the ball's pixels in a crop.
  void exposureStats(const cv::Mat& crop, const ProbeTable& table, double& saturated, double& mean) const;
  ProbeEstimate finish(ShCoefficients sh, const Circle& ball);
};

// A sphere rendered with the estimate (diffuse + specular) for debug images, size x size RGB8,
// seen from the probe camera.
cv::Mat renderShadedSphere(const ProbeEstimate& estimate, int size, double exposure);

}  // namespace marvis_lighting

// An HDR light probe from an ordinary 8-bit webcam by exposure bracketing: the camera's
// response curve, recovered once (Debevec & Malik, OpenCV's CalibrateDebevec) and saved,
// and the merge of one bracket into a radiance crop of the ball.
//
// Why the merge is not OpenCV's MergeDebevec on the frames: the ball may move between the
// bracket's frames, so each frame is moved onto the bracket's mean ball first, and moving
// resamples. Resampling 8-bit values would average a clipped pixel with an unclipped one into
// a value that looks valid; so each frame is linearised and weighted per camera pixel (see
// bracketWeight: not MergeDebevec's hat, which lets a short exposure's noise win), weight x
// radiance and weight are moved, and the merge is their ratio per pixel: a weighted mean in
// linear values (MergeDebevec averages logs), before the crop averages pixels into the crop's.
#pragma once

#include "marvis_lighting/ball_detector.hpp"

#include <opencv2/core.hpp>

#include <algorithm>
#include <array>
#include <string>
#include <vector>

namespace marvis_lighting {

// 8-bit value -> linear exposure (radiance x exposure time), per channel, in units where the
// sensor saturates at 1: radiance is then in "saturation at exposure 1", the convention of
// inverse gamma (255 -> 1), so that a bracket's estimate and a single frame's agree in scale.
struct ResponseCurve {
  std::array<std::array<float, 3>, 256> inverse{};  // [8-bit value][channel R, G, B]

  static ResponseCurve fromGamma(double gamma = 2.2);
  // From brackets of a (nearly) static scene: frames[k] (8-bit RGB, all one size) taken at
  // exposures[k] (any unit, > 0, at least two distinct). Throws std::invalid_argument on a
  // bad bracket.
  static ResponseCurve calibrate(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures);
  // Text file: 256 lines, each one value (all channels) or three (R G B). load throws
  // std::runtime_error naming the file when it is missing, short, negative, not finite,
  // decreasing or 0 throughout.
  void save(const std::string& path) const;
  static ResponseCurve load(const std::string& path);
};

// How far an 8-bit value is trusted: fully up to 230, falling to 0 at 254 (a sensor's knee and
// clip). The merge multiplies it by the frame's exposure time squared, the inverse variance of
// its radiance under read noise. Debevec's hat also distrusts dark values, but a dark value of a
// long exposure is the best reading of a dim pixel there is: with the hat, where the long
// exposures read 0 (weight 0) the shortest one's noise, divided by its tiny exposure time, won.
inline float bracketWeight(int value) { return std::clamp((254 - value) / 24.0f, 0.0f, 1.0f); }

// What is wrong with a bracket ("" when usable): no frames, a frame that is not 8-bit RGB,
// sizes that differ, an exposure that is not finite and positive, fewer than two distinct
// exposures, or a frame count other than `expected` (when > 0: a missing exposure).
std::string checkBracket(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures, int expected = 0);

// The mean of the balls a bracket's frames show (centre and radius): the geometry it is merged in.
Circle meanBall(const std::vector<Circle>& balls);

// The radiance (CV_32FC3, w x w, cropBall's pixel convention) of the ball in a bracket whose
// frame k shows it at balls[k], cropped at the balls' mean. A pixel clipped in every frame keeps the shortest
// exposure's (lower-bound) value, one black in every frame the longest exposure's.
cv::Mat mergeBracketCrop(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures,
                         const std::vector<Circle>& balls, const ResponseCurve& response, int w);

// How far the scene moved from frame `from` to frame `to` of a bracket (pixels, to minus
// from), within `roi`: the radiance of the longer exposure, where it is unclipped and the
// shorter one reads it, matched by inverse-compositional Lucas-Kanade (translation only, linear
// radiance, the longer frame's gradients). A dark frame shows no outline of the ball, but the
// brighter reflections it shares with the next longer exposure place it. Zero when they share
// too little or the answer runs beyond 3 px; `shared` (if given) says how many pixels matched.
cv::Point2d bracketShift(const cv::Mat& from, double from_exposure, const cv::Mat& to, double to_exposure,
                         const ResponseCurve& response, const cv::Rect& roi, int* shared = nullptr);

// The whole-image merge of a static bracket (CV_32FC3), for debug images and tests.
cv::Mat mergeBracket(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures,
                     const ResponseCurve& response);

}  // namespace marvis_lighting

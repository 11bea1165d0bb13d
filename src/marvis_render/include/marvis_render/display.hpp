// How a render joins the camera's picture. The ray caster works in linear radiance (the SH
// light times the transfer function's colour); the camera delivers gamma-encoded 8-bit values
// at its own exposure. So the render is scaled by an exposure gain and gamma-encoded before
// it is blended over the colour image. Without either, the lit skin came out several times
// darker than the real face under the same light: a linear 0.2 was shown as 51 of 255 where
// the camera shows 124.
#pragma once

#include <opencv2/core.hpp>

#include <optional>
#include <vector>

namespace marvis_render {

struct DisplayMapping {
  float gain = 1.0f;   // exposure: linear render value -> the camera's linear value
  float gamma = 2.2f;  // the camera's encoding (8-bit = 255 * linear^(1 / gamma))
};

// out = alpha * encode(gain * colour / alpha) + (1 - alpha) * rgb8 per channel; rgba is the
// ray caster's CV_32FC4 (associated colour, alpha), rgb8 CV_8UC3 of the same size.
// Throws std::invalid_argument on other types or sizes.
void compositeOver(const cv::Mat& rgba, const cv::Mat& rgb8, const DisplayMapping& mapping, cv::Mat& out);
// CV_8UC4 straight colour, encoded the same way, for the published volume image.
cv::Mat toDisplayRgba8(const cv::Mat& rgba, const DisplayMapping& mapping);

// The gain that makes the render's opaque pixels (alpha >= min_alpha) as bright as the camera
// image at the same pixels: their mean linear luminance once shown (scaled, clipped at white
// per channel, as the camera clips) equals the camera's, decoded with `gamma`, its black pixels
// left out. Nothing when fewer than min_pixels pixels qualify (every 3rd row and column is
// looked at).
std::optional<float> exposureMatchingGain(const cv::Mat& rgba, const cv::Mat& rgb8, float gamma, float min_alpha = 0.9f,
                                          int min_pixels = 300);

// Smooths the gain over frames in log space, so that it follows the camera's automatic
// exposure without flicker; holds the last value when a frame gives none.
class ExposureMatcher {
 public:
  explicit ExposureMatcher(float smoothing = 0.8f, float initial = 1.0f) : smoothing_(smoothing), gain_(initial) {}
  float update(std::optional<float> target);
  float gain() const { return gain_; }
  bool settled() const { return frames_ > 0; }

 private:
  float smoothing_, gain_;
  int frames_ = 0;
};

}  // namespace marvis_render

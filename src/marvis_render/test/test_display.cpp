// How the render joins the camera image: gamma encoding (a linear 0.2 is 124 of 255, not 51),
// alpha blending in the camera's encoding, and the exposure gain that makes the render as
// bright as the camera shows the same surface.
#include "marvis_render/display.hpp"
#include "marvis_render/ray_caster.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace marvis_render;

namespace {

cv::Mat uniformRender(float linear, float alpha, cv::Size size = {64, 48}) {
  return cv::Mat(size, CV_32FC4, cv::Scalar(linear * alpha, linear * alpha, linear * alpha, alpha));
}

}  // namespace

TEST(Display, LinearRenderIsGammaEncodedBeforeBlending) {
  const cv::Mat render = uniformRender(0.2f, 1.0f);
  const cv::Mat black(render.size(), CV_8UC3, cv::Scalar::all(0));
  cv::Mat out;
  compositeOver(render, black, DisplayMapping{1.0f, 2.2f}, out);
  EXPECT_NEAR(out.at<cv::Vec3b>(10, 10)[0], std::round(255 * std::pow(0.2, 1 / 2.2)), 1);  // 124
  cv::Mat old;
  blendOver(render, black, old);  // what the renderer published before: the linear value as it is
  EXPECT_NEAR(old.at<cv::Vec3b>(10, 10)[0], 51, 1);
  // Gamma 1 and gain 1: the same as the plain blend.
  const cv::Mat half = uniformRender(0.5f, 0.6f);
  const cv::Mat grey(half.size(), CV_8UC3, cv::Scalar::all(100));
  cv::Mat a, b;
  compositeOver(half, grey, DisplayMapping{1.0f, 1.0f}, a);
  blendOver(half, grey, b);
  EXPECT_LE(cv::norm(a, b, cv::NORM_INF), 1.0);
}

TEST(Display, TransparentPixelsKeepTheCameraImage) {
  const cv::Mat render = uniformRender(0.9f, 0.0f);
  cv::Mat camera(render.size(), CV_8UC3, cv::Scalar(10, 120, 230)), out;
  compositeOver(render, camera, DisplayMapping{3.0f, 2.2f}, out);
  EXPECT_EQ(cv::norm(out, camera, cv::NORM_INF), 0.0);
}

TEST(Display, ExposureGainMatchesTheCameraBrightness) {
  // The camera shows the surface 1.7 times as bright (linear) as the render computes it.
  const cv::Mat render = uniformRender(0.2f, 1.0f, {200, 150});
  const uchar shown = cv::saturate_cast<uchar>(255 * std::pow(1.7 * 0.2, 1 / 2.2));
  cv::Mat camera(render.size(), CV_8UC3, cv::Scalar::all(shown));
  camera(cv::Rect(0, 0, 40, 40)).setTo(cv::Scalar::all(0));  // black (no signal) is left out
  const auto gain = exposureMatchingGain(render, camera, 2.2f);
  ASSERT_TRUE(gain.has_value());
  EXPECT_NEAR(*gain, 1.7, 0.03);
  cv::Mat out;
  compositeOver(render, camera, DisplayMapping{*gain, 2.2f}, out);
  EXPECT_NEAR(out.at<cv::Vec3b>(100, 100)[0], shown, 2);
  // Where the camera clips, the display clips the render alike: the shown brightness still matches.
  cv::Mat bright(render.size(), CV_8UC3, cv::Scalar::all(shown));
  bright(cv::Rect(0, 0, 100, 150)).setTo(cv::Scalar::all(255));
  cv::Mat half_clipped = render.clone();
  half_clipped(cv::Rect(0, 0, 100, 150)).setTo(cv::Scalar(0.9, 0.9, 0.9, 1.0));  // a highlight the camera clipped
  const auto g2 = exposureMatchingGain(half_clipped, bright, 2.2f);
  ASSERT_TRUE(g2.has_value());
  cv::Mat shown_out;
  compositeOver(half_clipped, bright, DisplayMapping{*g2, 2.2f}, shown_out);
  EXPECT_NEAR(cv::mean(shown_out)[0], cv::mean(bright)[0], 3.0);
  // Too few opaque pixels: no estimate.
  EXPECT_FALSE(exposureMatchingGain(uniformRender(0.2f, 0.3f, {200, 150}), camera, 2.2f).has_value());
}

TEST(Display, ExposureMatcherFollowsSmoothlyAndHoldsWithoutAnEstimate) {
  ExposureMatcher m(0.8f);
  EXPECT_FLOAT_EQ(m.update(2.0f), 2.0f);  // the first estimate is taken as it is
  float g = 0;
  for (int i = 0; i < 60; ++i) g = m.update(4.0f);
  EXPECT_NEAR(g, 4.0f, 0.01f);
  EXPECT_FLOAT_EQ(m.update(std::nullopt), g);
  EXPECT_FLOAT_EQ(m.update(std::nanf("")), g);
  const float next = m.update(8.0f);
  EXPECT_GT(next, g);
  EXPECT_LT(next, 8.0f);  // one step, not a jump
}

TEST(Display, BadInputIsRefused) {
  cv::Mat out;
  const cv::Mat render = uniformRender(0.2f, 1.0f);
  EXPECT_THROW(compositeOver(render, cv::Mat(10, 10, CV_8UC3), DisplayMapping(), out), std::invalid_argument);
  EXPECT_THROW(compositeOver(cv::Mat(48, 64, CV_8UC3), cv::Mat(48, 64, CV_8UC3), DisplayMapping(), out),
               std::invalid_argument);
  EXPECT_THROW(compositeOver(render, cv::Mat(48, 64, CV_8UC3), DisplayMapping{1.0f, 0.0f}, out), std::invalid_argument);
}

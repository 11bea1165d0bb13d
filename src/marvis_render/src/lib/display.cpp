#include "marvis_render/display.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <stdexcept>

namespace marvis_render {
namespace {

constexpr int kLut = 4096;

// 8-bit encoding of a straight linear value in [0, 1], and the decoding of 8-bit values,
// tabulated for one gamma.
struct Encoder {
  float gamma = 0;
  std::array<float, kLut + 1> lut;
  std::array<float, 256> decode;
  explicit Encoder(float g) : gamma(g) {
    for (int i = 0; i <= kLut; ++i) lut[std::size_t(i)] = 255.0f * std::pow(float(i) / kLut, 1.0f / g);
    for (int i = 0; i < 256; ++i) decode[std::size_t(i)] = std::pow(i / 255.0f, g);
  }
  float operator()(float linear) const { return lut[std::size_t(std::clamp(linear, 0.0f, 1.0f) * kLut + 0.5f)]; }
};

// The tables for `gamma`, made again only when the gamma changes (every frame uses them).
const Encoder& encoderFor(float gamma) {
  thread_local std::unique_ptr<Encoder> cached;
  if (!cached || cached->gamma != gamma) cached = std::make_unique<Encoder>(gamma);
  return *cached;
}

void check(const cv::Mat& rgba, const cv::Mat* rgb8, const DisplayMapping& m) {
  if (rgba.type() != CV_32FC4) throw std::invalid_argument("display: the render must be CV_32FC4");
  if (rgb8 && (rgb8->type() != CV_8UC3 || rgb8->size() != rgba.size()))
    throw std::invalid_argument("display: the colour image must be CV_8UC3 of the render's size");
  if (!(m.gamma > 0) || !(m.gain >= 0) || !std::isfinite(m.gain))
    throw std::invalid_argument("display: gamma must be positive and the gain finite and non-negative");
}

}  // namespace

void compositeOver(const cv::Mat& rgba, const cv::Mat& rgb8, const DisplayMapping& m, cv::Mat& out) {
  check(rgba, &rgb8, m);
  const Encoder& encode = encoderFor(m.gamma);
  out.create(rgb8.size(), CV_8UC3);
  for (int v = 0; v < rgb8.rows; ++v) {
    const cv::Vec4f* a = rgba.ptr<cv::Vec4f>(v);
    const cv::Vec3b* b = rgb8.ptr<cv::Vec3b>(v);
    cv::Vec3b* o = out.ptr<cv::Vec3b>(v);
    for (int u = 0; u < rgb8.cols; ++u) {
      const float alpha = std::min(1.0f, a[u][3]);
      if (alpha <= 0) {
        o[u] = b[u];
        continue;
      }
      const float k = m.gain / alpha;
      for (int c = 0; c < 3; ++c)
        o[u][c] = cv::saturate_cast<uchar>(alpha * encode(a[u][c] * k) + (1 - alpha) * b[u][c]);
    }
  }
}

cv::Mat toDisplayRgba8(const cv::Mat& rgba, const DisplayMapping& m) {
  check(rgba, nullptr, m);
  const Encoder& encode = encoderFor(m.gamma);
  cv::Mat out(rgba.size(), CV_8UC4);
  // Most of the image is empty (the volume covers the head): its pixel once.
  const uchar black = cv::saturate_cast<uchar>(encode(0.0f));
  const cv::Vec4b empty(black, black, black, 0);
  for (int v = 0; v < rgba.rows; ++v) {
    const cv::Vec4f* a = rgba.ptr<cv::Vec4f>(v);
    cv::Vec4b* o = out.ptr<cv::Vec4b>(v);
    for (int u = 0; u < rgba.cols; ++u) {
      if (a[u][3] <= 1e-6f && a[u][0] == 0 && a[u][1] == 0 && a[u][2] == 0) {
        o[u] = empty;
        continue;
      }
      const float alpha = std::min(1.0f, a[u][3]);
      const float k = alpha > 1e-6f ? m.gain / alpha : 0.0f;
      o[u] = cv::Vec4b(cv::saturate_cast<uchar>(encode(a[u][0] * k)), cv::saturate_cast<uchar>(encode(a[u][1] * k)),
                       cv::saturate_cast<uchar>(encode(a[u][2] * k)), cv::saturate_cast<uchar>(alpha * 255.0f));
    }
  }
  return out;
}

std::optional<float> exposureMatchingGain(const cv::Mat& rgba, const cv::Mat& rgb8, float gamma, float min_alpha,
                                          int min_pixels) {
  check(rgba, &rgb8, DisplayMapping{1.0f, gamma});
  const std::array<float, 256>& decode = encoderFor(gamma).decode;
  const float w[3] = {0.2126f, 0.7152f, 0.0722f};
  std::vector<cv::Vec3f> render;  // straight linear colour of the opaque pixels
  double camera = 0;
  for (int v = 0; v < rgba.rows; v += 3) {
    const cv::Vec4f* a = rgba.ptr<cv::Vec4f>(v);
    const cv::Vec3b* b = rgb8.ptr<cv::Vec3b>(v);
    for (int u = 0; u < rgba.cols; u += 3) {
      const float alpha = a[u][3];
      if (alpha < min_alpha) continue;
      const cv::Vec3b& c = b[u];
      // Clipped camera pixels stay in: the display clips the render the same way.
      if (std::max({c[0], c[1], c[2]}) <= 5) continue;  // black: no signal
      camera += w[0] * decode[c[0]] + w[1] * decode[c[1]] + w[2] * decode[c[2]];
      render.emplace_back(a[u][0] / alpha, a[u][1] / alpha, a[u][2] / alpha);
    }
  }
  if (int(render.size()) < min_pixels) return std::nullopt;
  // The gain whose display, clipped at white per channel as the encoding clips it, is as bright
  // on average as the camera's pixels: the clipped mean grows with the gain, so bisect (in log).
  auto shown = [&](float g) {
    double sum = 0;
    for (const cv::Vec3f& r : render)
      sum += w[0] * std::min(1.0f, g * r[0]) + w[1] * std::min(1.0f, g * r[1]) + w[2] * std::min(1.0f, g * r[2]);
    return sum;
  };
  float lo = std::log(1e-3f), hi = std::log(1e3f);
  if (shown(std::exp(hi)) < camera) return std::exp(hi);  // the render is black where the camera is not
  for (int i = 0; i < 24; ++i) {
    const float mid = 0.5f * (lo + hi);
    (shown(std::exp(mid)) < camera ? lo : hi) = mid;
  }
  return std::exp(0.5f * (lo + hi));
}

float ExposureMatcher::update(std::optional<float> target) {
  if (!target || !(*target > 0) || !std::isfinite(*target)) return gain_;
  const float t = std::clamp(*target, 1e-3f, 1e3f);
  gain_ = frames_++ == 0 ? t : std::exp(smoothing_ * std::log(gain_) + (1 - smoothing_) * std::log(t));
  return gain_;
}

}  // namespace marvis_render

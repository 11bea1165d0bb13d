// A render's RGBA as the rest of MARVIS takes it: blended over a camera image, or as 8-bit
// straight-alpha RGBA for publishing and PNGs.
#include "marvis_render/ray_caster.hpp"

#include <algorithm>
#include <stdexcept>

namespace marvis_render {

void blendOver(const cv::Mat& rgba, const cv::Mat& rgb8, cv::Mat& out) {
  if (rgba.type() != CV_32FC4 || rgb8.type() != CV_8UC3 || rgba.size() != rgb8.size())
    throw std::invalid_argument("blendOver: needs CV_32FC4 and CV_8UC3 images of one size");
  out.create(rgb8.size(), CV_8UC3);
  for (int v = 0; v < rgb8.rows; ++v) {
    const cv::Vec4f* a = rgba.ptr<cv::Vec4f>(v);
    const cv::Vec3b* b = rgb8.ptr<cv::Vec3b>(v);
    cv::Vec3b* o = out.ptr<cv::Vec3b>(v);
    for (int u = 0; u < rgb8.cols; ++u)
      for (int c = 0; c < 3; ++c)
        o[u][c] = cv::saturate_cast<uchar>(255.0f * std::min(1.0f, a[u][c]) + (1 - a[u][3]) * b[u][c]);
  }
}

cv::Mat toRgba8(const cv::Mat& rgba) {
  cv::Mat out(rgba.size(), CV_8UC4);
  for (int v = 0; v < rgba.rows; ++v) {
    const cv::Vec4f* a = rgba.ptr<cv::Vec4f>(v);
    cv::Vec4b* o = out.ptr<cv::Vec4b>(v);
    for (int u = 0; u < rgba.cols; ++u) {
      const float alpha = a[u][3];
      const float k = alpha > 1e-6f ? 255.0f / alpha : 0.0f;
      o[u] = cv::Vec4b(cv::saturate_cast<uchar>(a[u][0] * k), cv::saturate_cast<uchar>(a[u][1] * k),
                       cv::saturate_cast<uchar>(a[u][2] * k), cv::saturate_cast<uchar>(alpha * 255.0f));
    }
  }
  return out;
}

}  // namespace marvis_render

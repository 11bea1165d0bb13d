#include "marvis_tracking/rectification.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace marvis_tracking {
namespace {

bool hasFocalLengths(const std::array<double, 9>& K) {
  return K[0] > 0 && K[4] > 0 && std::isfinite(K[0] + K[4] + K[2] + K[5]);
}
bool hasFocalLengths(const std::array<double, 12>& P) {
  return P[0] > 0 && P[5] > 0 && std::isfinite(P[0] + P[5] + P[2] + P[6]);
}
bool emptyP(const std::array<double, 12>& P) {
  for (double v : P)
    if (v != 0) return false;
  return true;
}

}  // namespace

PinholeCameraf rectifiedIntrinsics(const CameraCalibration& c) {
  PinholeCameraf k{};
  k.width = c.width, k.height = c.height;
  if (emptyP(c.P)) {
    k.fx = float(c.K[0]), k.fy = float(c.K[4]), k.cx = float(c.K[2]), k.cy = float(c.K[5]);
  } else {
    k.fx = float(c.P[0]), k.fy = float(c.P[5]), k.cx = float(c.P[2]), k.cy = float(c.P[6]);
  }
  return k;
}

bool isRectified(const CameraCalibration& c) {
  for (double d : c.D)
    if (d != 0) return false;
  if (emptyP(c.P)) return true;
  return c.P[0] == c.K[0] && c.P[5] == c.K[4] && c.P[2] == c.K[2] && c.P[6] == c.K[5] && c.P[1] == c.K[1];
}

Result<Rectifier> Rectifier::create(const CameraCalibration& c) {
  using R = Result<Rectifier>;
  if (c.width <= 0 || c.height <= 0)
    return R::failure("camera size " + std::to_string(c.width) + "x" + std::to_string(c.height) + " is not positive");
  if (std::size_t(c.width) * std::size_t(c.height) > kMaxRectifiedPixels)  // its maps would take 8 bytes a pixel
    return R::failure("camera size " + std::to_string(c.width) + "x" + std::to_string(c.height) +
                      " is larger than the " + std::to_string(kMaxRectifiedPixels) + " pixels accepted");
  if (!hasFocalLengths(c.K)) return R::failure("camera K has no usable focal length and principal point");
  if (!emptyP(c.P) && !hasFocalLengths(c.P))
    return R::failure("camera P has no usable focal length and principal point");
  if (!(c.D.empty() || c.D.size() == 4 || c.D.size() == 5 || c.D.size() == 8))
    return R::failure("camera D has " + std::to_string(c.D.size()) +
                      " coefficients; plumb_bob and rational_polynomial take 4, 5 or 8");
  for (double d : c.D)
    if (!std::isfinite(d)) return R::failure("camera D has a coefficient that is not finite");

  Rectifier r;
  r.camera_ = c;
  r.intrinsics_ = rectifiedIntrinsics(c);
  r.identity_ = isRectified(c);
  if (r.identity_) return r;
  const cv::Matx33d K(c.K.data());
  const PinholeCameraf& p = r.intrinsics_;
  const cv::Matx33d P(p.fx, 0, p.cx, 0, p.fy, p.cy, 0, 0, 1);
  // No R: images are rectified, not stereo-aligned (a monocular camera's R is the identity).
  cv::initUndistortRectifyMap(K, c.D.empty() ? cv::Mat() : cv::Mat(c.D), cv::noArray(), P, cv::Size(c.width, c.height),
                              CV_32FC1, r.map_x_, r.map_y_);
  return r;
}

void Rectifier::checkSize(const cv::Mat& image, const char* what) const {
  if (image.cols != camera_.width || image.rows != camera_.height)
    throw std::invalid_argument(std::string(what) + " is " + std::to_string(image.cols) + "x" +
                                std::to_string(image.rows) + " but its camera is " + std::to_string(camera_.width) +
                                "x" + std::to_string(camera_.height));
}

cv::Mat Rectifier::remap(const cv::Mat& image, int interpolation, const cv::Scalar& outside) const {
  checkSize(image, "image");
  if (identity_) return image;
  cv::Mat out;
  cv::remap(image, out, map_x_, map_y_, interpolation, cv::BORDER_CONSTANT, outside);
  return out;
}

namespace {

// One rectified depth pixel from the raw image at (x, y): bilinear between the four raw
// pixels around it when all hold depth within kSmoothDepthShare of each other (one surface),
// the nearest raw pixel otherwise. Taking the nearest everywhere puts each depth up to half a
// pixel off its ray, a fixed pattern over the image that fusion does not average away (the
// model of a Kinect v1 lens was 0.6 mm worse in median for it).
constexpr float kSmoothDepthShare = 0.03f;

template <typename T>
bool hasDepth(T d) {
  if constexpr (std::is_floating_point_v<T>) return d > 0 && std::isfinite(d);
  return d > 0;
}

template <typename T>
T sampleDepth(const cv::Mat& raw, float x, float y, T none) {
  if (!(x >= -0.5f && y >= -0.5f && x < raw.cols - 0.5f && y < raw.rows - 0.5f)) return none;
  // Rounded and floored without libm calls (five per pixel were a third of the time); x, y >= -0.5.
  const int xn = std::min(int(x + 0.5f), raw.cols - 1), yn = std::min(int(y + 0.5f), raw.rows - 1);
  const T nearest = raw.at<T>(yn, xn);
  const int x0 = int(x) - (x < 0), y0 = int(y) - (y < 0);
  if (x0 < 0 || y0 < 0 || x0 + 1 >= raw.cols || y0 + 1 >= raw.rows) return nearest;
  const T d00 = raw.at<T>(y0, x0), d01 = raw.at<T>(y0, x0 + 1), d10 = raw.at<T>(y0 + 1, x0),
          d11 = raw.at<T>(y0 + 1, x0 + 1);
  if (!(hasDepth(d00) && hasDepth(d01) && hasDepth(d10) && hasDepth(d11))) return nearest;
  const float lo = float(std::min(std::min(d00, d01), std::min(d10, d11)));
  const float hi = float(std::max(std::max(d00, d01), std::max(d10, d11)));
  if (hi - lo > kSmoothDepthShare * lo) return nearest;
  const float ax = x - float(x0), ay = y - float(y0);
  const float top = float(d00) + ax * (float(d01) - float(d00));
  const float bottom = float(d10) + ax * (float(d11) - float(d10));
  const float d = top + ay * (bottom - top);
  if constexpr (std::is_floating_point_v<T>) return T(d);
  return T(d + 0.5f);  // d > 0: rounds as lround does
}

template <typename T>
void rectifyDepthInto(const cv::Mat& raw, const cv::Mat& map_x, const cv::Mat& map_y, T none, cv::Mat& out) {
  for (int v = 0; v < out.rows; ++v) {
    const float* mx = map_x.ptr<float>(v);
    const float* my = map_y.ptr<float>(v);
    T* o = out.ptr<T>(v);
    for (int u = 0; u < out.cols; ++u) o[u] = sampleDepth<T>(raw, mx[u], my[u], none);
  }
}

}  // namespace

cv::Mat Rectifier::rectifyDepth(const cv::Mat& depth) const {
  if (depth.type() != CV_16UC1 && depth.type() != CV_32FC1)
    throw std::invalid_argument("depth must be CV_16UC1 (mm) or CV_32FC1 (m)");
  checkSize(depth, "depth");
  if (identity_) return depth;
  cv::Mat out(depth.size(), depth.type());
  if (depth.type() == CV_32FC1)
    rectifyDepthInto<float>(depth, map_x_, map_y_, std::numeric_limits<float>::quiet_NaN(), out);
  else
    rectifyDepthInto<uint16_t>(depth, map_x_, map_y_, uint16_t(0), out);
  return out;
}

cv::Mat Rectifier::rectifyColour(const cv::Mat& image, bool nearest) const {
  return remap(image, nearest ? cv::INTER_NEAREST : cv::INTER_LINEAR, cv::Scalar::all(0));
}

}  // namespace marvis_tracking

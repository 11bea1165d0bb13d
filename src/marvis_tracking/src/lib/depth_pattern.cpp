#include "marvis_tracking/depth_pattern.hpp"

#include <Eigen/Dense>

#include "marvis_msgs/atomic_file.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <vector>

namespace marvis_tracking {

float DepthPattern::errorAt(int x, int y, float z_m) const {
  const float z = std::clamp(z_m, z_min_m, z_max_m);
  return offset_m.at<float>(y, x) + slope.at<float>(y, x) * z;
}

namespace {

// Branch-free rows (selects, no libm call), so that GCC runs them across SIMD lanes: the
// Rectify nodelet takes the pattern off every frame.
void removeRowMm(const uint16_t* src, uint16_t* dst, const float* offset, const float* slope, int n, float z_min,
                 float z_max) {
  for (int x = 0; x < n; ++x) {
    const float z = float(src[x]) * 0.001f;
    const float zc = std::min(std::max(z, z_min), z_max);
    const float mm = (z - (offset[x] + slope[x] * zc)) * 1000.0f + 0.5f;
    const int v = int(std::min(std::max(mm, 1.0f), 65535.0f));
    dst[x] = src[x] ? uint16_t(v) : uint16_t(0);  // no reading stays none
  }
}

void removeRowM(const float* src, float* dst, const float* offset, const float* slope, int n, float z_min,
                float z_max) {
  for (int x = 0; x < n; ++x) {
    const float z = src[x];
    const float zc = std::min(std::max(z, z_min), z_max);
    const float corrected = z - (offset[x] + slope[x] * zc);
    dst[x] = z > 0 ? corrected : z;  // no reading (0, NaN) stays none
  }
}

}  // namespace

cv::Mat removeDepthPattern(const DepthPattern& p, const cv::Mat& raw) {
  if (p.empty()) return raw;
  if (raw.cols != p.width || raw.rows != p.height)
    throw std::invalid_argument("depth is " + std::to_string(raw.cols) + "x" + std::to_string(raw.rows) +
                                " but its depth pattern was calibrated at " + std::to_string(p.width) + "x" +
                                std::to_string(p.height));
  if (raw.type() != CV_16UC1 && raw.type() != CV_32FC1)
    throw std::invalid_argument("depth must be CV_16UC1 (mm) or CV_32FC1 (m) to remove its pattern");
  cv::Mat out(raw.size(), raw.type());
  for (int y = 0; y < raw.rows; ++y) {
    const float* offset = p.offset_m.ptr<float>(y);
    const float* slope = p.slope.ptr<float>(y);
    if (raw.type() == CV_16UC1)
      removeRowMm(raw.ptr<uint16_t>(y), out.ptr<uint16_t>(y), offset, slope, raw.cols, p.z_min_m, p.z_max_m);
    else
      removeRowM(raw.ptr<float>(y), out.ptr<float>(y), offset, slope, raw.cols, p.z_min_m, p.z_max_m);
  }
  return out;
}

// ---- file ---------------------------------------------------------------------------------

namespace {

constexpr char kMagic[8] = {'M', 'A', 'R', 'V', 'I', 'S', 'D', 'P'};
constexpr std::uint32_t kVersion = 1;
struct FileHeader {
  char magic[8];
  std::uint32_t version;
  std::int32_t width, height, walls;
  float z_min_m, z_max_m;
};
static_assert(sizeof(FileHeader) == 32, "the header is 32 bytes on disk");

// Bounds no sensor's real pattern comes near: a file beyond them is not a pattern.
constexpr float kMaxOffsetM = 0.2f, kMaxSlope = 0.2f;

}  // namespace

Result<DepthPattern> loadDepthPattern(const std::string& path) {
  using R = Result<DepthPattern>;
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return R::failure("cannot open depth pattern " + path);
  const std::streamoff size = in.tellg();
  in.seekg(0);
  FileHeader h{};
  if (size < std::streamoff(sizeof h) || !in.read(reinterpret_cast<char*>(&h), sizeof h))
    return R::failure("depth pattern " + path + " is too short for its header");
  if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0)
    return R::failure(path + " is not a depth pattern (no MARVISDP header)");
  if (h.version != kVersion)
    return R::failure("depth pattern " + path + " has version " + std::to_string(h.version) + ", this build reads " +
                      std::to_string(kVersion));
  if (h.width <= 0 || h.height <= 0 || std::size_t(h.width) * std::size_t(h.height) > kMaxRectifiedPixels)
    return R::failure("depth pattern " + path + " claims a size of " + std::to_string(h.width) + "x" +
                      std::to_string(h.height));
  const std::size_t pixels = std::size_t(h.width) * std::size_t(h.height);
  if (std::uint64_t(size) != sizeof h + 2 * pixels * sizeof(float))  // checked before allocating
    return R::failure("depth pattern " + path + " has " + std::to_string(size) + " bytes, its header says " +
                      std::to_string(sizeof h + 2 * pixels * sizeof(float)));
  if (!(std::isfinite(h.z_min_m) && std::isfinite(h.z_max_m) && h.z_min_m > 0 && h.z_max_m >= h.z_min_m &&
        h.z_max_m < 100) ||
      h.walls < 0)
    return R::failure("depth pattern " + path + " has no valid range");
  DepthPattern p;
  p.width = h.width, p.height = h.height, p.walls = h.walls;
  p.z_min_m = h.z_min_m, p.z_max_m = h.z_max_m;
  p.offset_m.create(h.height, h.width, CV_32FC1);
  p.slope.create(h.height, h.width, CV_32FC1);
  for (cv::Mat* m : {&p.offset_m, &p.slope})
    if (!in.read(reinterpret_cast<char*>(m->data), std::streamsize(pixels * sizeof(float))))
      return R::failure("depth pattern " + path + " ends early");
  for (const auto& [m, bound] : {std::pair{&p.offset_m, kMaxOffsetM}, {&p.slope, kMaxSlope}})
    for (int y = 0; y < m->rows; ++y)
      for (int x = 0; x < m->cols; ++x) {
        const float v = m->at<float>(y, x);
        if (!(std::abs(v) <= bound))
          return R::failure("depth pattern " + path + " has a value out of range at pixel (" + std::to_string(x) +
                            ", " + std::to_string(y) + ")");
      }
  return p;
}

Result<bool> saveDepthPattern(const DepthPattern& p, const std::string& path) {
  if (p.empty() || p.offset_m.type() != CV_32FC1 || p.slope.type() != CV_32FC1 || p.offset_m.size() != p.slope.size() ||
      p.offset_m.cols != p.width || p.offset_m.rows != p.height)
    return Result<bool>::failure("the depth pattern to save is empty or inconsistent");
  FileHeader h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.version = kVersion;
  h.width = p.width, h.height = p.height, h.walls = p.walls;
  h.z_min_m = p.z_min_m, h.z_max_m = p.z_max_m;
  try {
    marvis_msgs::writeFileAtomically(path, "depth pattern", [&](std::ostream& out) {
      out.write(reinterpret_cast<const char*>(&h), sizeof h);
      for (const cv::Mat* m : {&p.offset_m, &p.slope}) {
        const cv::Mat c = m->isContinuous() ? *m : m->clone();
        out.write(reinterpret_cast<const char*>(c.data), std::streamsize(c.total() * sizeof(float)));
      }
    });
  } catch (const std::exception& e) {
    return Result<bool>::failure(e.what());
  }
  return true;
}

// ---- calibration --------------------------------------------------------------------------

namespace {

// The ray (x/z, y/z) that raw pixel (u, v) sees: plumb_bob (k1, k2, p1, p2, k3) inverted by
// Newton's method. OpenCV's undistortPoints gives up near a Kinect lens's corners (it returns
// the distorted coordinates), which would bend the wall there into a false pattern. NaN where
// it does not converge: that pixel is not calibrated.
cv::Vec2f undistortedRay(const CameraCalibration& c, double u, double v) {
  const double xd = (u - c.K[2]) / c.K[0], yd = (v - c.K[5]) / c.K[4];
  auto coefficient = [&](std::size_t i) { return i < c.D.size() ? c.D[i] : 0.0; };
  const double k1 = coefficient(0), k2 = coefficient(1), p1 = coefficient(2), p2 = coefficient(3), k3 = coefficient(4);
  struct Residual {
    double r2, radial, ex, ey;  // ex, ey: the ray distorted minus the pixel's coordinates
  };
  auto residual = [&](double x, double y) {
    const double r2 = x * x + y * y, radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    return Residual{r2, radial, x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) - xd,
                    y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y - yd};
  };
  double x = xd, y = yd;
  for (int i = 0; i < 30; ++i) {
    const Residual f = residual(x, y);
    if (std::abs(f.ex) + std::abs(f.ey) < 1e-12) return {float(x), float(y)};
    const double r2 = f.r2, radial = f.radial;
    const double dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2);                  // d radial / d r2
    const double a = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x;  // d ex / dx
    const double b = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y;           // d ex / dy = d ey / dx
    const double d = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x;  // d ey / dy
    const double det = a * d - b * b;
    if (!(std::abs(det) > 1e-12)) break;
    x -= (d * f.ex - b * f.ey) / det;
    y -= (a * f.ey - b * f.ex) / det;
  }
  const Residual f = residual(x, y);
  if (std::abs(f.ex) + std::abs(f.ey) < 1e-9 && std::isfinite(x + y)) return {float(x), float(y)};
  return {NAN, NAN};
}

}  // namespace

Result<DepthPatternCalibrator> DepthPatternCalibrator::create(const CameraCalibration& camera) {
  using R = Result<DepthPatternCalibrator>;
  const auto checked = Rectifier::create(camera);  // the same checks of size, K and D
  if (!checked) return R::failure(checked.error());
  DepthPatternCalibrator c;
  c.camera_ = camera;
  c.rays_.create(camera.height, camera.width, CV_32FC2);
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) c.rays_.at<cv::Vec2f>(y, x) = undistortedRay(camera, x, y);
  for (cv::Mat* m : {&c.n_, &c.sz_, &c.szz_, &c.se_, &c.sze_}) *m = cv::Mat::zeros(camera.height, camera.width, CV_64FC1);
  return c;
}

namespace {

struct Plane {
  Eigen::Vector3d normal;  // towards the camera's side: normal . X = offset > 0
  double offset = 0;
};

// Least-squares plane (orthogonal distances) of the readings where `use` is set.
bool fitPlane(const cv::Mat& z, const cv::Mat& rays, const cv::Mat& use, Plane& plane) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
  long n = 0;
  for (int y = 0; y < z.rows; ++y)
    for (int x = 0; x < z.cols; ++x) {
      if (!use.at<uint8_t>(y, x)) continue;
      const cv::Vec2f r = rays.at<cv::Vec2f>(y, x);
      const double d = z.at<float>(y, x);
      const Eigen::Vector3d X(d * r[0], d * r[1], d);
      sum += X;
      outer += X * X.transpose();
      ++n;
    }
  if (n < 3) return false;
  const Eigen::Vector3d mean = sum / double(n);
  const Eigen::Matrix3d cov = outer / double(n) - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  plane.normal = eig.eigenvectors().col(0);
  plane.offset = plane.normal.dot(mean);
  if (plane.offset < 0) plane.normal = -plane.normal, plane.offset = -plane.offset;
  return plane.offset > 0;
}

}  // namespace

Result<WallFit> DepthPatternCalibrator::add(const cv::Mat& raw) {
  using R = Result<WallFit>;
  if (raw.cols != camera_.width || raw.rows != camera_.height)
    return R::failure("wall depth is " + std::to_string(raw.cols) + "x" + std::to_string(raw.rows) +
                      " but the camera is " + std::to_string(camera_.width) + "x" + std::to_string(camera_.height));
  cv::Mat z;
  if (raw.type() == CV_16UC1)
    raw.convertTo(z, CV_32FC1, 0.001);
  else if (raw.type() == CV_32FC1)
    z = raw;
  else
    return R::failure("wall depth must be CV_16UC1 (mm) or CV_32FC1 (m)");
  // A reading: a finite positive range on a calibrated ray.
  cv::Mat readable(z.size(), CV_8UC1);
  long readings = 0;
  for (int y = 0; y < z.rows; ++y)
    for (int x = 0; x < z.cols; ++x) {
      const float d = z.at<float>(y, x);
      const bool ok = std::isfinite(d) && d > 0 && std::isfinite(rays_.at<cv::Vec2f>(y, x)[0]);
      readable.at<uint8_t>(y, x) = ok;
      readings += ok;
    }
  cv::Mat use = readable.clone();
  const long pixels = long(z.total());
  if (readings < pixels / 2)
    return R::failure("only " + std::to_string(100 * readings / pixels) +
                      " % of the view has depth: the wall must fill most of it");
  // Fit, then refit on the readings within 4 robust sigmas (at least 3 mm): objects before
  // the wall and the border's outliers drop out; the pattern and noise stay in.
  cv::Mat error(z.size(), CV_32FC1, cv::Scalar(0));
  Plane plane;
  long kept = readings;
  double rms = 0;
  for (int pass = 0; pass < 4; ++pass) {
    if (!fitPlane(z, rays_, use, plane)) return R::failure("no plane fits the readings");
    std::vector<float> abs_errors;
    abs_errors.reserve(std::size_t(readings));
    for (int y = 0; y < z.rows; ++y)
      for (int x = 0; x < z.cols; ++x) {
        if (!readable.at<uint8_t>(y, x)) continue;
        const float d = z.at<float>(y, x);
        const cv::Vec2f r = rays_.at<cv::Vec2f>(y, x);
        const double along = plane.normal.dot(Eigen::Vector3d(r[0], r[1], 1.0));
        const float e = along > 1e-6 ? float(d - plane.offset / along) : std::numeric_limits<float>::infinity();
        error.at<float>(y, x) = e;
        abs_errors.push_back(std::abs(e));
      }
    std::nth_element(abs_errors.begin(), abs_errors.begin() + abs_errors.size() / 2, abs_errors.end());
    const float bound = std::max(0.003f, 4.0f * 1.4826f * abs_errors[abs_errors.size() / 2]);
    kept = 0;
    double sum2 = 0;
    for (int y = 0; y < z.rows; ++y)
      for (int x = 0; x < z.cols; ++x) {
        const float e = error.at<float>(y, x);
        const bool in = readable.at<uint8_t>(y, x) && std::abs(e) <= bound;
        use.at<uint8_t>(y, x) = in;
        if (in) kept++, sum2 += double(e) * e;
      }
    rms = kept ? std::sqrt(sum2 / kept) : 0;
  }
  if (kept < readings * 7 / 10)
    return R::failure("only " + std::to_string(100 * kept / readings) +
                      " % of the readings lie on one plane: not a flat wall");
  if (rms > 0.02)
    return R::failure("the readings lie " + std::to_string(rms * 1000) + " mm RMS about their plane: not a flat wall");
  for (int y = 0; y < z.rows; ++y)
    for (int x = 0; x < z.cols; ++x) {
      if (!use.at<uint8_t>(y, x)) continue;
      const double d = z.at<float>(y, x), e = error.at<float>(y, x);
      n_.at<double>(y, x) += 1;
      sz_.at<double>(y, x) += d;
      szz_.at<double>(y, x) += d * d;
      se_.at<double>(y, x) += e;
      sze_.at<double>(y, x) += d * e;
      z_min_ = std::min(z_min_, d);
      z_max_ = std::max(z_max_, d);
    }
  ++walls_;
  WallFit fit;
  fit.distance_m = plane.offset;
  fit.tilt_deg = std::acos(std::clamp(std::abs(plane.normal.z()), 0.0, 1.0)) * 180.0 / M_PI;
  fit.rms_mm = rms * 1000.0;
  fit.points = int(kept);
  return fit;
}

Result<DepthPattern> DepthPatternCalibrator::finish(int min_walls) const {
  using R = Result<DepthPattern>;
  if (walls_ == 0) return R::failure("no wall was added");
  DepthPattern p;
  p.width = camera_.width, p.height = camera_.height, p.walls = walls_;
  p.z_min_m = float(z_min_), p.z_max_m = float(z_max_);
  p.offset_m = cv::Mat::zeros(camera_.height, camera_.width, CV_32FC1);
  p.slope = cv::Mat::zeros(camera_.height, camera_.width, CV_32FC1);
  // A slope needs readings over some range; below it the pixel's mean error serves every range.
  constexpr double kMinRangeSpread = 0.05;  // metres, standard deviation of a pixel's ranges
  long calibrated = 0;
  for (int y = 0; y < camera_.height; ++y)
    for (int x = 0; x < camera_.width; ++x) {
      const double n = n_.at<double>(y, x);
      if (n < std::max(1, min_walls)) continue;
      const double mz = sz_.at<double>(y, x) / n, me = se_.at<double>(y, x) / n;
      const double vz = szz_.at<double>(y, x) / n - mz * mz;
      const double cze = sze_.at<double>(y, x) / n - mz * me;
      const double slope = vz > kMinRangeSpread * kMinRangeSpread ? cze / vz : 0.0;
      p.slope.at<float>(y, x) = float(std::clamp(slope, double(-kMaxSlope), double(kMaxSlope)));
      p.offset_m.at<float>(y, x) =
          float(std::clamp(me - double(p.slope.at<float>(y, x)) * mz, double(-kMaxOffsetM), double(kMaxOffsetM)));
      ++calibrated;
    }
  if (calibrated == 0)
    return R::failure("no pixel was on " + std::to_string(min_walls) + " walls (" + std::to_string(walls_) +
                      " added): record more of the wall");
  return p;
}

}  // namespace marvis_tracking

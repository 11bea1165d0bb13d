#include "marvis_lighting/environment_map.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

namespace marvis_lighting {

Eigen::Vector3d latLongDirection(double u, double v) {
  const double theta = M_PI * v, phi = M_PI * (1.0 - 2.0 * u);
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

void latLongCoordinates(const Eigen::Vector3d& d, double& u, double& v) {
  const double theta = std::acos(std::clamp(d.z() / d.norm(), -1.0, 1.0));
  const double phi = std::atan2(d.y(), d.x());
  v = theta / M_PI;
  u = 0.5 * (1.0 - phi / M_PI);
}

Eigen::Vector3d EnvironmentMap::sample(const Eigen::Vector3d& dir) const {
  double u, v;
  latLongCoordinates(dir, u, v);
  const int w = radiance.cols, h = radiance.rows;
  const double x = u * w - 0.5, y = std::clamp(v * h - 0.5, 0.0, h - 1.0);
  const int x0 = int(std::floor(x)), y0 = std::min(int(y), h - 2);
  const double fx = x - x0, fy = y - y0;
  auto px = [&](int xi, int yi) {
    const cv::Vec3f& p = radiance.at<cv::Vec3f>(yi, ((xi % w) + w) % w);
    return Eigen::Vector3d(p[0], p[1], p[2]);
  };
  return (1 - fy) * ((1 - fx) * px(x0, y0) + fx * px(x0 + 1, y0)) +
         fy * ((1 - fx) * px(x0, y0 + 1) + fx * px(x0 + 1, y0 + 1));
}

double EnvironmentMap::meanLuminance() const {
  double sum = 0, weight = 0;
  for (int y = 0; y < radiance.rows; ++y) {
    const double w = std::cos(M_PI * y / radiance.rows) - std::cos(M_PI * (y + 1) / radiance.rows);
    for (int x = 0; x < radiance.cols; ++x) {
      const cv::Vec3f& p = radiance.at<cv::Vec3f>(y, x);
      sum += w * (0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]);
      weight += w;
    }
  }
  return sum / weight;
}

namespace {

// A Radiance file's header, read before OpenCV decodes it: OpenCV allocates the size the
// header claims (a 300-byte file claiming 40000 x 20000 pixels asked for 9.6 GB; found by
// fuzz_environment_map), and it would try every other codec on a file that is not one.
void checkRadianceHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read environment map '" + path + "'");
  std::string line;
  if (!std::getline(in, line) || line.rfind("#?", 0) != 0)
    throw std::runtime_error("environment map '" + path + "' is not a Radiance HDR file (no #?RADIANCE line)");
  for (int n = 0; std::getline(in, line) && !line.empty(); ++n)
    if (n > 128) throw std::runtime_error("environment map '" + path + "': no end to its header");
  char a[3] = {}, b[3] = {};
  long rows = 0, cols = 0;
  if (!std::getline(in, line) || std::sscanf(line.c_str(), "%2s %ld %2s %ld", a, &rows, b, &cols) != 4 || rows <= 0 ||
      cols <= 0)
    throw std::runtime_error("environment map '" + path + "': no resolution line after its header");
  if (double(rows) * double(cols) > double(kMaxEnvironmentPixels))
    throw std::runtime_error("environment map '" + path + "' claims " + std::to_string(cols) + " x " +
                             std::to_string(rows) + " pixels, more than the " + std::to_string(kMaxEnvironmentPixels) +
                             " accepted");
}

}  // namespace

EnvironmentMap loadEnvironmentMap(const std::string& path) {
  checkRadianceHeader(path);
  cv::Mat bgr;
  try {
    bgr = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {  // e.g. a header claiming a size over OpenCV's limit
    throw std::runtime_error("cannot read environment map '" + path + "': " + e.what());
  }
  if (bgr.empty()) throw std::runtime_error("cannot read environment map '" + path + "'");
  if (bgr.depth() != CV_32F)
    throw std::runtime_error("environment map '" + path + "' is not a floating-point (HDR) image");
  if (bgr.cols != 2 * bgr.rows)
    throw std::runtime_error("environment map '" + path + "' is not a 2:1 latitude-longitude map");
  if (!cv::checkRange(bgr)) throw std::runtime_error("environment map '" + path + "' has radiance that is not finite");
  EnvironmentMap env;
  cv::cvtColor(bgr, env.radiance, cv::COLOR_BGR2RGB);
  cv::max(env.radiance, 0.0, env.radiance);  // no negative radiance
  return env;
}

namespace {

// Exact integrals of the 9 basis functions over the patch phi in [p0, p1], cos(theta) in
// [c1, c0] (c0 > c1), with d_omega = dphi dcos. Every basis function is a polynomial in
// cos(theta) and sin(theta) times a trigonometric function of phi, so both factors have
// closed forms.
std::array<double, kShCount> basisIntegrals(double p0, double p1, double c1, double c0) {
  auto S = [](double c) { return 0.5 * (c * std::sqrt(1 - c * c) + std::asin(c)); };  // int sin
  auto SC = [](double c) { return -std::pow(1 - c * c, 1.5) / 3.0; };                 // int sin cos
  const double i1 = c0 - c1, ic = 0.5 * (c0 * c0 - c1 * c1), is = S(c0) - S(c1);
  const double isc = SC(c0) - SC(c1), iss = i1 - (c0 * c0 * c0 - c1 * c1 * c1) / 3.0;
  const double i3cc = (c0 * c0 * c0 - c0) - (c1 * c1 * c1 - c1);
  const double f1 = p1 - p0, fcos = std::sin(p1) - std::sin(p0), fsin = std::cos(p0) - std::cos(p1);
  const double fsin2 = 0.5 * (std::cos(2 * p0) - std::cos(2 * p1)) * 0.5;  // int sin cos
  const double fcos2 = 0.5 * (std::sin(2 * p1) - std::sin(2 * p0));        // int cos 2phi
  return {kSh0 * i1 * f1,    kSh1 * is * fsin,  kSh1 * ic * f1,    kSh1 * is * fcos,   kSh2 * iss * fsin2,
          kSh2 * isc * fsin, kSh20 * i3cc * f1, kSh2 * isc * fcos, kSh22 * iss * fcos2};
}

}  // namespace

ShCoefficients projectToSh(const EnvironmentMap& env) {
  const int w = env.radiance.cols, h = env.radiance.rows;
  ShCoefficients sh;
  for (int y = 0; y < h; ++y) {
    const double c0 = std::cos(M_PI * y / h), c1 = std::cos(M_PI * (y + 1) / h);
    for (int x = 0; x < w; ++x) {
      // Azimuth decreases with u: pixel x spans phi(x + 1) .. phi(x).
      const double p_hi = M_PI * (1.0 - 2.0 * x / w), p_lo = M_PI * (1.0 - 2.0 * (x + 1) / w);
      const auto wt = basisIntegrals(p_lo, p_hi, c1, c0);
      const cv::Vec3f& p = env.radiance.at<cv::Vec3f>(y, x);
      const Eigen::Vector3d L(p[0], p[1], p[2]);
      for (int i = 0; i < kShCount; ++i) sh.rgb[i] += wt[i] * L;
    }
  }
  return sh;
}

}  // namespace marvis_lighting

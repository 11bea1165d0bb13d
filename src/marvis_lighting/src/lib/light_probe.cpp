#include "marvis_lighting/light_probe.hpp"

#include "marvis_lighting/mirror_ball.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace marvis_lighting {
namespace {

constexpr int kSubPixels = 8;  // per side, for exact coverage of boundary pixels

double sinc(double x) { return x == 0 ? 1.0 : std::sin(M_PI * x) / (M_PI * x); }

// Normalised crop coordinate of a sub-pixel sample.
double normalized(int w, int pixel, int sub) { return 2.0 * (pixel + (sub + 0.5) / kSubPixels) / w - 1.0; }

}  // namespace

bool probeDirection(ProbeMapping mapping, double a, double b, Eigen::Vector3d& dir) {
  const double rho2 = a * a + b * b;
  if (rho2 > 1.0) return false;
  if (mapping == ProbeMapping::kMirrorBall) {
    dir = mirrorBallDirection(a, b);
    return true;
  }
  // Angular map (Eq. 5.6): the angle from the view axis grows linearly with the radius.
  const double rho = std::sqrt(rho2), phi = M_PI * rho;
  const double s = rho > 0 ? std::sin(phi) / rho : 0.0;
  // Centre looks back at the camera (-z), as the mirror ball's does.
  dir = Eigen::Vector3d(a * s, b * s, -std::cos(phi));
  return true;
}

void probeCoordinates(ProbeMapping mapping, const Eigen::Vector3d& dir, double& a, double& b) {
  const Eigen::Vector3d d = dir.normalized();
  // Angle from the direction back towards the camera (-z), and the azimuth around it.
  const double angle = std::acos(std::clamp(-d.z(), -1.0, 1.0));
  const double planar = std::hypot(d.x(), d.y());
  const double rho = mapping == ProbeMapping::kMirrorBall ? std::sin(angle / 2) : angle / M_PI;
  a = planar > 0 ? rho * d.x() / planar : 0.0;
  b = planar > 0 ? rho * d.y() / planar : 0.0;
}

double pixelSolidAngle(ProbeMapping mapping, int w, int x, int y) {
  // d_omega = 4 dA (mirror ball) or pi^2 sinc(rho) dA (angular map), integrated over the
  // part of the pixel inside the disc by sub-sampling.
  const double dA = (2.0 / w) * (2.0 / w) / (kSubPixels * kSubPixels);
  double omega = 0;
  for (int sy = 0; sy < kSubPixels; ++sy)
    for (int sx = 0; sx < kSubPixels; ++sx) {
      const double a = normalized(w, x, sx), b = normalized(w, y, sy), rho2 = a * a + b * b;
      if (rho2 > 1.0) continue;
      omega += (mapping == ProbeMapping::kMirrorBall ? 4.0 : M_PI * M_PI * sinc(std::sqrt(rho2))) * dA;
    }
  return omega;
}

double seedSincSolidAngle(int w, int x, int y) {
  const double a = 2.0 * (x + 0.5) / w - 1.0, b = 2.0 * (y + 0.5) / w - 1.0;
  const double rho = std::sqrt(a * a + b * b);
  if (rho > 1.0) return 0.0;
  return (2 * M_PI / w) * (2 * M_PI / w) * sinc(rho);
}

ProbeTable makeProbeTable(int w, ProbeMapping mapping) {
  if (w < 2) throw std::invalid_argument("probe table: w must be at least 2");
  ProbeTable t;
  t.w = w;
  t.mapping = mapping;
  for (int y = 0; y < w; ++y)
    for (int x = 0; x < w; ++x) {
      // Basis averaged over the pixel's sub-samples inside the disc, times their solid angle.
      std::array<double, kShCount> sum{};
      int inside = 0;
      const double dA = (2.0 / w) * (2.0 / w) / (kSubPixels * kSubPixels);
      for (int sy = 0; sy < kSubPixels; ++sy)
        for (int sx = 0; sx < kSubPixels; ++sx) {
          const double a = normalized(w, x, sx), b = normalized(w, y, sy);
          Eigen::Vector3d d;
          if (!probeDirection(mapping, a, b, d)) continue;
          ++inside;
          const double rho = std::sqrt(a * a + b * b);
          const double d_omega = (mapping == ProbeMapping::kMirrorBall ? 4.0 : M_PI * M_PI * sinc(rho)) * dA;
          const auto y9 = shBasis(d.normalized());
          for (int i = 0; i < kShCount; ++i) sum[i] += y9[i] * d_omega;
        }
      if (!inside) continue;
      // A rim pixel's value averages the ball with what lies beside it; taken as dark (a
      // black card behind the ball), the ball's own radiance is value / coverage.
      const double coverage = double(inside) / (kSubPixels * kSubPixels);
      t.pixels.push_back(y * w + x);
      t.coverage.push_back(float(coverage));
      std::array<float, kShCount> wt;
      for (int i = 0; i < kShCount; ++i) wt[i] = float(sum[i] / coverage);
      t.weight.push_back(wt);
    }
  addBackground(t);
  return t;
}

void addBackground(ProbeTable& t) {
  t.background.clear();
  const double rho_min = 1.0 + std::max(0.06, 6.0 / t.w);
  for (int y = 0; y < t.w; ++y)
    for (int x = 0; x < t.w; ++x)
      if (std::hypot(2.0 * (x + 0.5) / t.w - 1.0, 2.0 * (y + 0.5) / t.w - 1.0) >= rho_min)
        t.background.push_back(y * t.w + x);
  t.background_weight.fill(0.f);
  for (std::size_t n = 0; n < t.pixels.size(); ++n)
    for (int i = 0; i < kShCount; ++i) t.background_weight[i] += t.weight[n][i] * (1.f - t.coverage[n]);
}

Linearisation Linearisation::inverseGamma(double gamma) {
  if (!(gamma > 0)) throw std::invalid_argument("linearisation: gamma must be positive");
  Linearisation l;
  for (int v = 0; v < 256; ++v) l.table[v] = float(std::pow(v / 255.0, gamma));
  return l;
}

ShCoefficients estimateSh(const cv::Mat& crop, const ProbeTable& t, const Linearisation& lin) {
  if (crop.type() != CV_8UC3 || crop.cols != t.w || crop.rows != t.w)
    throw std::invalid_argument("estimateSh: expected a " + std::to_string(t.w) + "x" + std::to_string(t.w) +
                                " 8-bit RGB crop");
  float acc[kShCount][3] = {};
  const unsigned char* data = crop.ptr<unsigned char>(0);
  const std::size_t stride = crop.step[0];
  for (std::size_t n = 0; n < t.pixels.size(); ++n) {
    const int p = t.pixels[n];
    const unsigned char* px = data + (p / t.w) * stride + (p % t.w) * 3;
    const float r = lin.table[px[0]], g = lin.table[px[1]], b = lin.table[px[2]];
    const auto& wt = t.weight[n];
    for (int i = 0; i < kShCount; ++i) {
      acc[i][0] += wt[i] * r;
      acc[i][1] += wt[i] * g;
      acc[i][2] += wt[i] * b;
    }
  }
  float wall[3] = {};
  for (const int p : t.background) {
    const unsigned char* px = data + (p / t.w) * stride + (p % t.w) * 3;
    for (int c = 0; c < 3; ++c) wall[c] += lin.table[px[c]];
  }
  ShCoefficients sh;
  const float n_wall = std::max<std::size_t>(1, t.background.size());
  for (int i = 0; i < kShCount; ++i)
    for (int c = 0; c < 3; ++c) sh.rgb[i][c] = acc[i][c] - t.background_weight[i] * wall[c] / n_wall;
  return sh;
}

ShCoefficients estimateShLinear(const cv::Mat& crop, const ProbeTable& t) {
  if (crop.type() != CV_32FC3 || crop.cols != t.w || crop.rows != t.w)
    throw std::invalid_argument("estimateShLinear: expected a w x w float RGB crop");
  ShCoefficients sh;
  for (std::size_t n = 0; n < t.pixels.size(); ++n) {
    const int p = t.pixels[n];
    const cv::Vec3f& c = crop.at<cv::Vec3f>(p / t.w, p % t.w);
    for (int i = 0; i < kShCount; ++i) sh.rgb[i] += double(t.weight[n][i]) * Eigen::Vector3d(c[0], c[1], c[2]);
  }
  Eigen::Vector3d wall = Eigen::Vector3d::Zero();
  for (const int p : t.background) {
    const cv::Vec3f& c = crop.at<cv::Vec3f>(p / t.w, p % t.w);
    wall += Eigen::Vector3d(c[0], c[1], c[2]);
  }
  if (!t.background.empty()) wall /= double(t.background.size());
  for (int i = 0; i < kShCount; ++i) sh.rgb[i] -= double(t.background_weight[i]) * wall;
  return sh;
}

std::array<double, kShCount> greySh(const ShCoefficients& sh) {
  std::array<double, kShCount> g{};
  for (int i = 0; i < kShCount; ++i) g[i] = 0.2126 * sh.rgb[i].x() + 0.7152 * sh.rgb[i].y() + 0.0722 * sh.rgb[i].z();
  return g;
}

DominantLight dominantLight(const ShCoefficients& sh) {
  const auto f = greySh(sh);
  DominantLight light;
  // Basis order (1,-1) ~ y, (1,0) ~ z, (1,1) ~ x: the band-1 vector points to the light.
  // (The seed writes it as normalize(-f3, -f1, f2) in its own axis convention.)
  const Eigen::Vector3d d(f[3], f[1], f[2]);
  if (d.norm() < 1e-12) return light;  // no preferred direction
  light.direction = d.normalized();
  constexpr double c = 1.44395;  // = sqrt(3 / (4 pi)) * ... (Eq. 5.10)
  const auto y = shBasis(light.direction);
  double denom = 0;
  Eigen::Vector3d num = Eigen::Vector3d::Zero();
  for (int i = 0; i < kShCount; ++i) {
    num += c * y[i] * sh.rgb[i];
    denom += (c * y[i]) * (c * y[i]);
  }
  light.colour = (num / denom).cwiseMax(0.0);
  return light;
}

Eigen::Vector3d shade(const ShCoefficients& sh, const DominantLight& light, const Eigen::Vector3d& albedo,
                      const Eigen::Vector3d& normal, const Eigen::Vector3d& to_eye, double specular, double shininess) {
  const Eigen::Vector3d n = normal.normalized();
  const Eigen::Vector3d diffuse = albedo.cwiseProduct(irradiance(sh, n).cwiseMax(0.0)) / M_PI;
  const Eigen::Vector3d h = (light.direction + to_eye.normalized()).normalized();
  const double s = n.dot(light.direction) > 0 ? std::pow(std::max(0.0, n.dot(h)), shininess) : 0.0;
  return diffuse + specular * s * light.colour;
}

double averageRelativeAccuracy(const ShCoefficients& estimate, const ShCoefficients& truth) {
  const auto e = greySh(estimate), t = greySh(truth);
  double sum = 0;
  for (int i = 0; i < kShCount; ++i) sum += 1.0 - std::abs(e[i] - t[i]) / std::max(std::abs(t[i]), 1e-12);
  return sum / kShCount;
}

}  // namespace marvis_lighting

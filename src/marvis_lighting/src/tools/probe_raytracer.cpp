#include "probe_raytracer.hpp"

#include <Eigen/Dense>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace probe_rt {

Eigen::Vector3d directionAt(double u, double v) {
  const double phi = M_PI * (1.0 - 2.0 * u), theta = M_PI * v;
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

void coordinatesOf(const Eigen::Vector3d& dir, double& u, double& v) {
  const Eigen::Vector3d d = dir.normalized();
  v = std::acos(std::clamp(d.z(), -1.0, 1.0)) / M_PI;
  u = 0.5 - std::atan2(d.y(), d.x()) / (2.0 * M_PI);
}

LatLongMap readLatLong(const std::string& path) {
  const cv::Mat bgr = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  if (bgr.empty() || bgr.depth() != CV_32F || bgr.channels() != 3)
    throw std::runtime_error("'" + path + "' is not a float RGB image");
  LatLongMap map;
  cv::cvtColor(bgr, map.rgb, cv::COLOR_BGR2RGB);
  return map;
}

Eigen::Vector3d lookup(const LatLongMap& map, const Eigen::Vector3d& dir) {
  double u, v;
  coordinatesOf(dir, u, v);
  const int w = map.rgb.cols, h = map.rgb.rows;
  // Pixel i covers [i, i + 1) / w, its value sits at its centre.
  const double x = u * w - 0.5, y = std::clamp(v * h - 0.5, 0.0, h - 1.0);
  const int x0 = int(std::floor(x)), y0 = std::min(int(std::floor(y)), h - 2);
  const double fx = x - x0, fy = y - y0;
  auto at = [&](int xi, int yi) {
    const cv::Vec3f& p = map.rgb.at<cv::Vec3f>(yi, ((xi % w) + w) % w);
    return Eigen::Vector3d(p[0], p[1], p[2]);
  };
  return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
         fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
}

LatLongMap tabulate(int width, const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& f, int s) {
  LatLongMap map;
  map.rgb.create(width / 2, width, CV_32FC3);
#pragma omp parallel for
  for (int y = 0; y < map.rgb.rows; ++y)
    for (int x = 0; x < width; ++x) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      double weight = 0;
      for (int j = 0; j < s; ++j)
        for (int i = 0; i < s; ++i) {
          const double u = (x + (i + 0.5) / s) / width, v = (y + (j + 0.5) / s) / map.rgb.rows;
          const double wt = std::sin(M_PI * v);  // solid angle of the sample
          sum += wt * f(directionAt(u, v));
          weight += wt;
        }
      const Eigen::Vector3d c = sum / weight;
      map.rgb.at<cv::Vec3f>(y, x) = cv::Vec3f(float(c.x()), float(c.y()), float(c.z()));
    }
  return map;
}

bool reflectedDirection(const ProbeScene& scene, const Eigen::Vector3d& ray, Eigen::Vector3d& reflected) {
  // Camera at the origin: |t ray - C|^2 = R^2, nearest root.
  const Eigen::Vector3d& C = scene.ball_centre;
  const double b = ray.dot(C), disc = b * b - (C.squaredNorm() - scene.ball_radius * scene.ball_radius);
  if (disc < 0) return false;
  const double t = b - std::sqrt(disc);
  const Eigen::Vector3d n = (t * ray - C) / scene.ball_radius;
  reflected = ray - 2.0 * ray.dot(n) * n;
  return true;
}

namespace {

Eigen::Vector3d cameraRay(const PinholeCamera& k, double px, double py) {
  return Eigen::Vector3d((px - k.cx) / k.fx, (py - k.cy) / k.fy, 1.0).normalized();
}

}  // namespace

Eigen::Vector3d silhouette(const ProbeScene& scene) {
  // The outline's points on 128 rays from the projected centre (bisection on whether the
  // camera ray hits the ball), fitted with a least-squares (Kasa) circle.
  const PinholeCamera& k = scene.camera;
  const Eigen::Vector3d& C = scene.ball_centre;
  const double cx = k.fx * C.x() / C.z() + k.cx, cy = k.fy * C.y() / C.z() + k.cy;
  const double r0 = k.fx * scene.ball_radius / C.z();
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int i = 0; i < 128; ++i) {
    const double t = 2 * M_PI * i / 128, dx = std::cos(t), dy = std::sin(t);
    double lo = 0.5 * r0, hi = 2 * r0;
    for (int it = 0; it < 40; ++it) {
      const double mid = 0.5 * (lo + hi);
      Eigen::Vector3d r;
      (reflectedDirection(scene, cameraRay(k, cx + mid * dx, cy + mid * dy), r) ? lo : hi) = mid;
    }
    const double x = cx + lo * dx, y = cy + lo * dy;
    const Eigen::Vector3d row(x, y, 1);
    A += row * row.transpose();
    b -= row * (x * x + y * y);
  }
  const Eigen::Vector3d s = A.ldlt().solve(b);
  const double ex = -s(0) / 2, ey = -s(1) / 2;
  return {ex, ey, std::sqrt(ex * ex + ey * ey - s(2))};
}

namespace {

// Mean radiance over the pixel's stratified samples: the ball's reflection or the wall.
Eigen::Vector3d shadePixel(const LatLongMap& env, const ProbeScene& scene, int x, int y) {
  const int s = std::max(1, scene.samples);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int j = 0; j < s; ++j)
    for (int i = 0; i < s; ++i) {
      const Eigen::Vector3d ray = cameraRay(scene.camera, x - 0.5 + (i + 0.5) / s, y - 0.5 + (j + 0.5) / s);
      Eigen::Vector3d r;
      sum += reflectedDirection(scene, ray, r) ? lookup(env, scene.R_env_camera * r) : scene.wall;
    }
  return sum / double(s * s);
}

}  // namespace

cv::Mat renderProbe(const LatLongMap& env, const ProbeScene& scene) {
  const PinholeCamera& k = scene.camera;
  cv::Mat out(k.height, k.width, CV_32FC3,
              cv::Scalar(float(scene.wall.x()), float(scene.wall.y()), float(scene.wall.z())));
  // Only pixels near the ball need rays; the margin covers the silhouette's slight ellipticity.
  const Eigen::Vector3d s = silhouette(scene);
  const double m = 1.1 * s.z() + 3;
  const int x0 = std::max(0, int(s.x() - m)), x1 = std::min(k.width - 1, int(s.x() + m));
  const int y0 = std::max(0, int(s.y() - m)), y1 = std::min(k.height - 1, int(s.y() + m));
#pragma omp parallel for schedule(dynamic, 4)
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const Eigen::Vector3d c = shadePixel(env, scene, x, y);
      out.at<cv::Vec3f>(y, x) = cv::Vec3f(float(c.x()), float(c.y()), float(c.z()));
    }
  return out;
}

cv::Mat toWebcam8(const cv::Mat& linear, double exposure, double gamma, double noise, unsigned seed) {
  CV_Assert(linear.type() == CV_32FC3);
  cv::Mat out(linear.size(), CV_8UC3);
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, noise > 0 ? noise : 1.0);
  for (int y = 0; y < linear.rows; ++y)
    for (int x = 0; x < linear.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const double n = noise > 0 ? gauss(rng) : 0.0;
        const double v = std::clamp(double(linear.at<cv::Vec3f>(y, x)[c]) * exposure + n, 0.0, 1.0);
        out.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>(std::lround(255.0 * std::pow(v, 1.0 / gamma)));
      }
  return out;
}

}  // namespace probe_rt

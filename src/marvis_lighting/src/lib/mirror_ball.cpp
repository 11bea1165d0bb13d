#include "marvis_lighting/mirror_ball.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace marvis_lighting {

Eigen::Vector3d mirrorBallDirection(double a, double b) {
  // Orthographic view ray v = +z hits the ball where its normal is n = (a, b, -sqrt(1 - r^2));
  // the reflected ray r = v - 2 (v . n) n is the direction the seen radiance comes from.
  const Eigen::Vector3d v(0, 0, 1);
  const Eigen::Vector3d n(a, b, -std::sqrt(std::max(0.0, 1.0 - a * a - b * b)));
  return v - 2.0 * v.dot(n) * n;
}

MirrorBallView cropView(int w, const Eigen::Matrix3d& R_env_camera, int supersample) {
  MirrorBallView view;
  view.image_size = cv::Size(w, w);
  view.centre = Eigen::Vector2d((w - 1) / 2.0, (w - 1) / 2.0);
  view.radius_px = w / 2.0;
  view.R_env_camera = R_env_camera;
  view.supersample = supersample;
  return view;
}

cv::Mat renderMirrorBall(const EnvironmentMap& env, const MirrorBallView& view) {
  cv::Mat out(view.image_size, CV_32FC3, cv::Scalar::all(0));
  const int s = std::max(1, view.supersample);
  const int x0 = std::max(0, int(view.centre.x() - view.radius_px) - 1);
  const int x1 = std::min(out.cols - 1, int(view.centre.x() + view.radius_px) + 1);
  const int y0 = std::max(0, int(view.centre.y() - view.radius_px) - 1);
  const int y1 = std::min(out.rows - 1, int(view.centre.y() + view.radius_px) + 1);
#pragma omp parallel for schedule(dynamic, 4)
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (int sy = 0; sy < s; ++sy)
        for (int sx = 0; sx < s; ++sx) {
          const double a = (x + (sx + 0.5) / s - 0.5 - view.centre.x()) / view.radius_px;
          const double b = (y + (sy + 0.5) / s - 0.5 - view.centre.y()) / view.radius_px;
          if (a * a + b * b > 1.0) continue;  // background stays black
          sum += env.sample(view.R_env_camera * mirrorBallDirection(a, b));
        }
      const Eigen::Vector3d c = view.reflectance * sum / double(s * s);
      out.at<cv::Vec3f>(y, x) = cv::Vec3f(float(c.x()), float(c.y()), float(c.z()));
    }
  return out;
}

cv::Mat toLdr8(const cv::Mat& linear, double exposure, double gamma, double noise_sigma, std::uint64_t seed) {
  CV_Assert(linear.type() == CV_32FC3);
  cv::Mat out(linear.size(), CV_8UC3);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const double inv_gamma = 1.0 / gamma;
  for (int y = 0; y < linear.rows; ++y)
    for (int x = 0; x < linear.cols; ++x) {
      const cv::Vec3f& p = linear.at<cv::Vec3f>(y, x);
      cv::Vec3b& q = out.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) {
        double v = p[c] * exposure;
        if (noise_sigma > 0) v += noise_sigma * noise(rng);
        v = std::clamp(v, 0.0, 1.0);
        q[c] = static_cast<std::uint8_t>(std::lround(255.0 * std::pow(v, inv_gamma)));
      }
    }
  return out;
}

}  // namespace marvis_lighting

#include "marvis_sim/scene.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace marvis_sim {

// ---- face texture -----------------------------------------------------------------------

FaceTexture::FaceTexture() = default;

FaceTexture::FaceTexture(const cv::Mat& photo_rgb, const cv::Rect& box, const Eigen::Vector3d& nose_tip,
                         double face_width_m)
    : nose_tip_(nose_tip) {
  CV_Assert(photo_rgb.type() == CV_8UC3 && box.area() > 0);
  photo_rgb.convertTo(photo_linear_, CV_32FC3, 1.0 / 255.0);
  cv::pow(photo_linear_, 2.2, photo_linear_);  // undo the photo's gamma: albedo is linear
  box_centre_ = Eigen::Vector2d(box.x + 0.5 * box.width, box.y + 0.5 * box.height);
  box_half_ = Eigen::Vector2d(0.5 * box.width, 0.5 * box.height);
  // In a Viola-Jones box the nose tip sits on the centre line about 58 % down.
  nose_px_ = Eigen::Vector2d(box.x + 0.5 * box.width, box.y + 0.58 * box.height);
  px_per_m_ = box.width / face_width_m;
  // Skin tone from the cheeks and forehead: the middle of the box without eyes and mouth.
  const cv::Rect cheeks(box.x + box.width / 4, box.y + box.height / 5, box.width / 2, box.height / 8);
  const cv::Scalar mean = cv::mean(photo_linear_(cheeks & cv::Rect(0, 0, photo_rgb.cols, photo_rgb.rows)));
  skin_ = Eigen::Vector3d(mean[0], mean[1], mean[2]);
}

Eigen::Vector3d FaceTexture::albedo(const Eigen::Vector3d& p, const Eigen::Vector3d& n) const {
  if (photo_linear_.empty()) return skin_;
  // Patient's left (+y) is the photo's right; up (+z) is the photo's up.
  const double u = nose_px_.x() + (p.y() - nose_tip_.y()) * px_per_m_;
  const double v = nose_px_.y() - (p.z() - nose_tip_.z()) * px_per_m_;
  // Feathered ellipse around the face box, and only where the surface faces forward.
  const double ex = (u - box_centre_.x()) / (1.0 * box_half_.x());
  const double ey = (v - box_centre_.y()) / (1.25 * box_half_.y());
  const double r = std::sqrt(ex * ex + ey * ey);
  const double w_ellipse = std::clamp((1.15 - r) / 0.3, 0.0, 1.0);
  const double w_front = std::clamp((n.x() - 0.1) / 0.3, 0.0, 1.0);
  const double w = w_ellipse * w_front;
  if (w <= 0 || u < 0 || v < 0 || u > photo_linear_.cols - 1 || v > photo_linear_.rows - 1) return skin_;
  // Bilinear lookup (u, v lie inside the photo, checked above).
  const int x0 = std::min(int(u), photo_linear_.cols - 2), y0 = std::min(int(v), photo_linear_.rows - 2);
  const float fx = float(u - x0), fy = float(v - y0);
  const cv::Vec3f c = (1 - fy) * ((1 - fx) * photo_linear_.at<cv::Vec3f>(y0, x0) + fx * photo_linear_.at<cv::Vec3f>(y0, x0 + 1)) +
                      fy * ((1 - fx) * photo_linear_.at<cv::Vec3f>(y0 + 1, x0) + fx * photo_linear_.at<cv::Vec3f>(y0 + 1, x0 + 1));
  return w * Eigen::Vector3d(c[0], c[1], c[2]) + (1 - w) * skin_;
}

// ---- hand occluder ----------------------------------------------------------------------

namespace {

// Ray (unit dir) against a capsule a-b of radius r (closed form).
bool capsule(const Eigen::Vector3d& ro, const Eigen::Vector3d& rd, const Eigen::Vector3d& a,
             const Eigen::Vector3d& b, double r, double& t, Eigen::Vector3d& n) {
  const Eigen::Vector3d ba = b - a, oa = ro - a;
  const double baba = ba.dot(ba), bard = ba.dot(rd), baoa = ba.dot(oa), rdoa = rd.dot(oa), oaoa = oa.dot(oa);
  const double A = baba - bard * bard, B = baba * rdoa - baoa * bard, C = baba * oaoa - baoa * baoa - r * r * baba;
  double h = B * B - A * C;
  if (h < 0) return false;
  double hit = (-B - std::sqrt(h)) / A;
  const double y = baoa + hit * bard;
  if (!(y > 0 && y < baba)) {
    const Eigen::Vector3d oc = y <= 0 ? oa : Eigen::Vector3d(ro - b);
    const double b2 = rd.dot(oc), c2 = oc.dot(oc) - r * r;
    h = b2 * b2 - c2;
    if (h <= 0) return false;
    hit = -b2 - std::sqrt(h);
  }
  if (hit <= 0) return false;
  const Eigen::Vector3d p = ro + hit * rd;
  const double s = std::clamp((p - a).dot(ba) / baba, 0.0, 1.0);
  n = (p - (a + s * ba)).normalized();
  t = hit;
  return true;
}

}  // namespace

bool intersectHand(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double& t, Eigen::Vector3d& normal) {
  struct Bone { Eigen::Vector3d a, b; double r; };
  // Palm as a flat cluster of thick capsules, fingers pointing up (-y in the camera frame).
  static const Bone bones[] = {
      {{-0.03, 0.0, 0}, {0.03, 0.0, 0}, 0.022},   {{-0.03, 0.04, 0}, {0.03, 0.04, 0}, 0.022},
      {{-0.03, -0.035, 0}, {-0.035, -0.10, 0}, 0.009}, {{-0.01, -0.04, 0}, {-0.01, -0.115, 0}, 0.009},
      {{0.01, -0.04, 0}, {0.012, -0.11, 0}, 0.009},   {{0.03, -0.035, 0}, {0.036, -0.09, 0}, 0.008},
      {{0.045, 0.03, 0}, {0.09, -0.02, 0}, 0.010},   {{0.0, 0.06, 0}, {0.0, 0.14, 0}, 0.025}};
  const double len = dir.norm();
  const Eigen::Vector3d rd = dir / len;
  bool hit = false;
  for (const Bone& bone : bones) {
    double tb;
    Eigen::Vector3d nb;
    if (capsule(origin, rd, bone.a, bone.b, bone.r, tb, nb) && (!hit || tb < t * len)) {
      t = tb / len;
      normal = nb;
      hit = true;
    }
  }
  return hit;
}

// ---- renderer ---------------------------------------------------------------------------

std::uint8_t encodeGamma(double linear) {
  return std::uint8_t(std::lround(255.0 * std::pow(std::clamp(linear, 0.0, 1.0), 1.0 / 2.2)));
}

SceneRenderer::SceneRenderer(const PinholeCamera& camera, const HeadModel& head, const FaceTexture& texture,
                             const SceneLighting& lighting, double wall_distance_m)
    : camera_(camera), head_(head), texture_(texture), lighting_(lighting) {
  // Background: the real environment seen through the camera, on a wall whose depth the
  // sensor measures (tilted 20 deg about the vertical so that it is not one constant).
  background_linear_.create(camera.height, camera.width, CV_32FC3);
  background_depth_.create(camera.height, camera.width, CV_32FC1);
  background_cos_.create(camera.height, camera.width, CV_32FC1);
  const Eigen::Vector3d wall_normal = Eigen::Vector3d(std::sin(0.35), 0, -std::cos(0.35));
  const Eigen::Vector3d wall_point(0, 0, wall_distance_m);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d d = camera.ray(u, v);
      const Eigen::Vector3d L = lighting.environment.sample(lighting.R_world_camera * d.normalized());
      background_linear_.at<cv::Vec3f>(v, u) = cv::Vec3f(float(L.x()), float(L.y()), float(L.z()));
      const double t = wall_point.dot(wall_normal) / d.dot(wall_normal);
      background_depth_.at<float>(v, u) = float(t);
      background_cos_.at<float>(v, u) = float(std::abs(wall_normal.dot(d.normalized())));
    }
}

Eigen::Vector3d SceneRenderer::shade(const Eigen::Vector3d& albedo, const Eigen::Vector3d& n_cam) const {
  const Eigen::Vector3d E = marvis_lighting::irradiance(lighting_.sh_world, lighting_.R_world_camera * n_cam);
  return albedo.cwiseProduct(E.cwiseMax(0.0)) / M_PI;
}

RenderedFrame SceneRenderer::render(const Eigen::Isometry3d& camera_from_head,
                                    const Eigen::Isometry3d* camera_from_hand, std::uint64_t noise_seed) const {
  RenderedFrame f;
  f.depth_m = background_depth_.clone();
  f.cos_incidence = background_cos_.clone();
  f.label = cv::Mat(camera_.height, camera_.width, CV_8UC1, cv::Scalar(0));
  cv::Mat linear = background_linear_.clone();
  const Eigen::Isometry3d head_from_camera = camera_from_head.inverse();
  const Eigen::Isometry3d hand_from_camera = camera_from_hand ? camera_from_hand->inverse() : Eigen::Isometry3d::Identity();
  const double max_depth = camera_from_head.translation().norm() + 0.5;

#pragma omp parallel for schedule(dynamic, 8)
  for (int v = 0; v < camera_.height; ++v)
    for (int u = 0; u < camera_.width; ++u) {
      const Eigen::Vector3d d = camera_.ray(u, v);
      double t_best = f.depth_m.at<float>(v, u);
      Eigen::Vector3d n_cam, colour;
      int label = 0;
      double t;
      Eigen::Vector3d n;
      if (head_.intersect(head_from_camera.translation(), head_from_camera.linear() * d, 0.05,
                          std::min(t_best, max_depth), t, n) && t < t_best) {
        t_best = t;
        n_cam = camera_from_head.linear() * n;
        const Eigen::Vector3d p_head = head_from_camera * Eigen::Vector3d(t * d);
        colour = shade(texture_.albedo(p_head, n), n_cam);
        label = 1;
      }
      if (camera_from_hand && intersectHand(hand_from_camera.translation(), hand_from_camera.linear() * d, t, n) &&
          t < t_best) {
        t_best = t;
        n_cam = camera_from_hand->linear() * n;
        colour = shade(Eigen::Vector3d(0.42, 0.26, 0.19), n_cam);
        label = 2;
      }
      if (label == 0) continue;
      f.depth_m.at<float>(v, u) = float(t_best);
      f.cos_incidence.at<float>(v, u) = float(std::abs(n_cam.dot(d.normalized())));
      f.label.at<uint8_t>(v, u) = uint8_t(label);
      linear.at<cv::Vec3f>(v, u) = cv::Vec3f(float(colour.x()), float(colour.y()), float(colour.z()));
    }

  // Sensor: exposure, noise, clipping, gamma, 8 bits.
  f.rgb.create(camera_.height, camera_.width, CV_8UC3);
  std::mt19937_64 rng(noise_seed);
  std::normal_distribution<double> noise(0.0, lighting_.colour_noise);
  for (int v = 0; v < camera_.height; ++v)
    for (int u = 0; u < camera_.width; ++u) {
      const cv::Vec3f& c = linear.at<cv::Vec3f>(v, u);
      cv::Vec3b& out = f.rgb.at<cv::Vec3b>(v, u);
      for (int k = 0; k < 3; ++k) out[k] = encodeGamma(c[k] * lighting_.exposure + noise(rng));
    }
  return f;
}

cv::Mat SceneRenderer::background() const {
  cv::Mat rgb(camera_.height, camera_.width, CV_8UC3);
  for (int v = 0; v < camera_.height; ++v)
    for (int u = 0; u < camera_.width; ++u) {
      const cv::Vec3f& c = background_linear_.at<cv::Vec3f>(v, u);
      for (int k = 0; k < 3; ++k) rgb.at<cv::Vec3b>(v, u)[k] = encodeGamma(c[k] * lighting_.exposure);
    }
  return rgb;
}

}  // namespace marvis_sim

#include "marvis_sim/scene.hpp"

#include "marvis_sim/motion.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace marvis_sim {

// ---- camera lens (plumb_bob) -------------------------------------------------------------

Eigen::Vector2d LensCamera::distort(const Eigen::Vector2d& m) const {
  const double x = m.x(), y = m.y(), r2 = x * x + y * y;
  const double radial = 1 + r2 * (D[0] + r2 * (D[1] + r2 * D[4]));
  return {x * radial + 2 * D[2] * x * y + D[3] * (r2 + 2 * x * x),
          y * radial + D[2] * (r2 + 2 * y * y) + 2 * D[3] * x * y};
}

Eigen::Vector3d LensCamera::undistortedRay(double u, double v) const {
  const Eigen::Vector2d target((u - cx) / fx, (v - cy) / fy);
  Eigen::Vector2d m = target;
  for (int i = 0; i < 30; ++i) {
    const Eigen::Vector2d residual = distort(m) - target;
    if (residual.norm() < 1e-14) break;
    // Jacobian of plumb_bob at m.
    const double x = m.x(), y = m.y(), r2 = x * x + y * y;
    const double radial = 1 + r2 * (D[0] + r2 * (D[1] + r2 * D[4]));
    const double dradial = D[0] + 2 * D[1] * r2 + 3 * D[4] * r2 * r2;  // d radial / d r2
    Eigen::Matrix2d J;
    J << radial + 2 * x * x * dradial + 2 * D[2] * y + 6 * D[3] * x, 2 * x * y * dradial + 2 * D[2] * x + 2 * D[3] * y,
        2 * x * y * dradial + 2 * D[2] * x + 2 * D[3] * y, radial + 2 * y * y * dradial + 6 * D[2] * y + 2 * D[3] * x;
    m -= J.inverse() * residual;
  }
  if (!((distort(m) - target).norm() < 1e-9)) return Eigen::Vector3d::Constant(std::nan(""));
  return {m.x(), m.y(), 1.0};
}

Eigen::Vector2d LensCamera::project(const Eigen::Vector3d& p) const {
  const Eigen::Vector2d m = distort(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
  return {fx * m.x() + cx, fy * m.y() + cy};
}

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
  const cv::Vec3f c =
      (1 - fy) * ((1 - fx) * photo_linear_.at<cv::Vec3f>(y0, x0) + fx * photo_linear_.at<cv::Vec3f>(y0, x0 + 1)) +
      fy * ((1 - fx) * photo_linear_.at<cv::Vec3f>(y0 + 1, x0) + fx * photo_linear_.at<cv::Vec3f>(y0 + 1, x0 + 1));
  return w * Eigen::Vector3d(c[0], c[1], c[2]) + (1 - w) * skin_;
}

// ---- hand occluder ----------------------------------------------------------------------

namespace {

// Ray (unit dir) against a capsule a-b of radius r (closed form).
bool capsule(const Eigen::Vector3d& ro, const Eigen::Vector3d& rd, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
             double r, double& t, Eigen::Vector3d& n) {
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
  struct Bone {
    Eigen::Vector3d a, b;
    double r;
  };
  // Palm as a flat cluster of thick capsules, fingers pointing up (-y in the camera frame).
  static const Bone bones[] = {
      {{-0.03, 0.0, 0}, {0.03, 0.0, 0}, 0.022},        {{-0.03, 0.04, 0}, {0.03, 0.04, 0}, 0.022},
      {{-0.03, -0.035, 0}, {-0.035, -0.10, 0}, 0.009}, {{-0.01, -0.04, 0}, {-0.01, -0.115, 0}, 0.009},
      {{0.01, -0.04, 0}, {0.012, -0.11, 0}, 0.009},    {{0.03, -0.035, 0}, {0.036, -0.09, 0}, 0.008},
      {{0.045, 0.03, 0}, {0.09, -0.02, 0}, 0.010},     {{0.0, 0.06, 0}, {0.0, 0.14, 0}, 0.025}};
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

// ---- body and chair ----------------------------------------------------------------------

namespace {

// Ray (unit dir) against an ellipsoid about the origin with the given semi-axes.
bool ellipsoid(const Eigen::Vector3d& ro, const Eigen::Vector3d& rd, const Eigen::Vector3d& semi, double& t,
               Eigen::Vector3d& n) {
  const Eigen::Vector3d o = ro.cwiseQuotient(semi), d = rd.cwiseQuotient(semi);
  const double a = d.dot(d), b = o.dot(d), c = o.dot(o) - 1;
  const double h = b * b - a * c;
  if (h < 0) return false;
  const double hit = (-b - std::sqrt(h)) / a;
  if (hit <= 0) return false;
  t = hit;
  n = (ro + hit * rd).cwiseQuotient(semi.cwiseProduct(semi)).normalized();
  return true;
}

// Ray (unit dir) against an axis-aligned box about the origin (slabs).
bool box(const Eigen::Vector3d& ro, const Eigen::Vector3d& rd, const Eigen::Vector3d& half, double& t,
         Eigen::Vector3d& n) {
  double t_near = -1e30, t_far = 1e30;
  int axis = -1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(rd[k]) < 1e-12) {
      if (std::abs(ro[k]) > half[k]) return false;
      continue;
    }
    double t0 = (-half[k] - ro[k]) / rd[k], t1 = (half[k] - ro[k]) / rd[k];
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > t_near) {
      t_near = t0;
      axis = k;
    }
    t_far = std::min(t_far, t1);
  }
  if (t_near > t_far || t_near <= 0 || axis < 0) return false;
  t = t_near;
  n = Eigen::Vector3d::Zero();
  n[axis] = rd[axis] > 0 ? -1 : 1;
  return true;
}

}  // namespace

PosedBody poseBody(const BodyParams& body, const Eigen::AlignedBox3d& skin, const Eigen::Isometry3d& camera_from_head) {
  // The torso turns with a share of the head's rotation away from facing the camera upright.
  const Eigen::Matrix3d facing = neutralPose(1.0).linear();
  const Eigen::Quaterniond turn(camera_from_head.linear() * facing.transpose());
  const Eigen::Matrix3d torso_axes = Eigen::Quaterniond::Identity().slerp(body.torso_turn_share, turn) * facing;
  // Below the skin box: the shoulder line shoulder_drop under its bottom (the chin), the
  // torso's centre 0.21 m below that (its top hidden by the shoulders), a little behind.
  const double x0 = skin.center().x(), z_bottom = skin.min().z();
  const Eigen::Vector3d& semi = body.torso_semi_axes;
  PosedBody p;
  p.camera_from_torso = Eigen::Isometry3d::Identity();
  p.camera_from_torso.linear() = torso_axes;
  const double shoulder_z = 0.21;  // above the torso's centre
  p.camera_from_torso.translation() =
      camera_from_head.translation() +
      torso_axes * Eigen::Vector3d(x0 - 0.03, 0, z_bottom - body.shoulder_drop - shoulder_z);
  p.shoulder_left = p.camera_from_torso * Eigen::Vector3d(0, body.shoulder_half_width, shoulder_z);
  p.shoulder_right = p.camera_from_torso * Eigen::Vector3d(0, -body.shoulder_half_width, shoulder_z);
  // The neck starts inside the head (above the skin's bottom) and ends inside the torso.
  p.neck_top = camera_from_head * Eigen::Vector3d(x0 - 0.02, 0, z_bottom + 0.05);
  p.neck_bottom = p.camera_from_torso * Eigen::Vector3d(0, 0, shoulder_z);
  // Chair back: 2 cm behind the back, from 20 cm below the torso's centre up to about the chin.
  const double front = -semi.x() - 0.02, top = shoulder_z + body.shoulder_drop - 0.02, bottom = -0.20;
  p.chair_half_extents = Eigen::Vector3d(0.015, semi.y() + 0.06, 0.5 * (top - bottom));
  p.camera_from_chair = p.camera_from_torso * Eigen::Translation3d(front - 0.015, 0, 0.5 * (top + bottom));
  return p;
}

BodyPart intersectBody(const PosedBody& b, const BodyParams& params, const Eigen::Vector3d& origin,
                       const Eigen::Vector3d& dir, double& t, Eigen::Vector3d& normal) {
  const double len = dir.norm();
  const Eigen::Vector3d rd = dir / len;
  BodyPart part = BodyPart::None;
  double best = 1e30, hit;
  Eigen::Vector3d n;
  auto keep = [&](BodyPart what, const Eigen::Vector3d& n_camera) {
    if (hit < best) {
      best = hit;
      normal = n_camera;
      part = what;
    }
  };
  if (capsule(origin, rd, b.neck_top, b.neck_bottom, params.neck_radius, hit, n)) keep(BodyPart::Neck, n);
  if (capsule(origin, rd, b.shoulder_left, b.shoulder_right, params.shoulder_radius, hit, n)) keep(BodyPart::Torso, n);
  const Eigen::Isometry3d torso_from_camera = b.camera_from_torso.inverse();
  if (ellipsoid(torso_from_camera * origin, torso_from_camera.linear() * rd, params.torso_semi_axes, hit, n))
    keep(BodyPart::Torso, b.camera_from_torso.linear() * n);
  const Eigen::Isometry3d chair_from_camera = b.camera_from_chair.inverse();
  if (box(chair_from_camera * origin, chair_from_camera.linear() * rd, b.chair_half_extents, hit, n))
    keep(BodyPart::Chair, b.camera_from_chair.linear() * n);
  if (part != BodyPart::None) t = best / len;
  return part;
}

// ---- renderer ---------------------------------------------------------------------------

std::uint8_t encodeGamma(double linear) {
  return std::uint8_t(std::lround(255.0 * std::pow(std::clamp(linear, 0.0, 1.0), 1.0 / 2.2)));
}

SceneRenderer::SceneRenderer(const LensCamera& camera, const HeadModel& head, const FaceTexture& texture,
                             const SceneLighting& lighting, double wall_distance_m)
    : camera_(camera), head_(head), texture_(texture), lighting_(lighting) {
  // Background: the real environment seen through the camera, on a wall whose depth the
  // sensor measures (tilted 20 deg about the vertical so that it is not one constant).
  background_linear_.create(camera.height, camera.width, CV_32FC3);
  background_depth_.create(camera.height, camera.width, CV_32FC1);
  background_cos_.create(camera.height, camera.width, CV_32FC1);
  rays_.resize(std::size_t(camera.width) * camera.height);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) rays_[std::size_t(v) * camera.width + u] = camera.ray(u, v);
  const Eigen::Vector3d wall_normal = Eigen::Vector3d(std::sin(0.35), 0, -std::cos(0.35));
  const Eigen::Vector3d wall_point(0, 0, wall_distance_m);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d& d = rays_[std::size_t(v) * camera.width + u];
      if (!std::isfinite(d.x())) {  // outside what the lens images: nothing
        background_linear_.at<cv::Vec3f>(v, u) = cv::Vec3f(0, 0, 0);
        background_depth_.at<float>(v, u) = 0;
        background_cos_.at<float>(v, u) = 0;
        continue;
      }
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
                                    const Eigen::Isometry3d* camera_from_hand, std::uint64_t noise_seed,
                                    double exposure_gain) const {
  RenderedFrame f;
  f.depth_m = background_depth_.clone();
  f.cos_incidence = background_cos_.clone();
  f.label = cv::Mat(camera_.height, camera_.width, CV_8UC1, cv::Scalar(0));
  f.occluder = cv::Mat(camera_.height, camera_.width, CV_8UC1, cv::Scalar(0));
  cv::Mat linear = background_linear_.clone();
  const Eigen::Isometry3d head_from_camera = camera_from_head.inverse();
  const Eigen::Isometry3d hand_from_camera =
      camera_from_hand ? camera_from_hand->inverse() : Eigen::Isometry3d::Identity();
  const double max_depth = camera_from_head.translation().norm() + 0.5;
  const PosedBody body = has_body_ ? poseBody(body_, head_.skinBounds(), camera_from_head) : PosedBody{};

#pragma omp parallel for schedule(dynamic, 8)
  for (int v = 0; v < camera_.height; ++v)
    for (int u = 0; u < camera_.width; ++u) {
      const Eigen::Vector3d& d = rays_[std::size_t(v) * camera_.width + u];
      if (!std::isfinite(d.x())) continue;
      double t_best = f.depth_m.at<float>(v, u);
      Eigen::Vector3d n_cam, colour;
      int label = 0;
      double t;
      Eigen::Vector3d n;
      if (head_.intersect(head_from_camera.translation(), head_from_camera.linear() * d, 0.05,
                          std::min(t_best, max_depth), t, n) &&
          t < t_best) {
        t_best = t;
        n_cam = camera_from_head.linear() * n;
        const Eigen::Vector3d p_head = head_from_camera * Eigen::Vector3d(t * d);
        colour = shade(texture_.albedo(p_head, n), n_cam);
        label = 1;
      }
      if (has_body_) {
        const BodyPart part = intersectBody(body, body_, Eigen::Vector3d::Zero(), d, t, n);
        if (part != BodyPart::None && t < t_best) {
          t_best = t;
          n_cam = n;
          const Eigen::Vector3d& albedo = part == BodyPart::Neck    ? texture_.skinTone()
                                          : part == BodyPart::Torso ? body_.clothing_albedo
                                                                    : body_.chair_albedo;
          colour = shade(albedo, n_cam);
          label = part == BodyPart::Chair ? 4 : 3;
        }
      }
      if (camera_from_hand && intersectHand(hand_from_camera.translation(), hand_from_camera.linear() * d, t, n) &&
          t < t_best) {
        t_best = t;
        n_cam = camera_from_hand->linear() * n;
        colour = shade(Eigen::Vector3d(0.42, 0.26, 0.19), n_cam);
        label = 2;
        f.occluder.at<uint8_t>(v, u) = 255;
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
  const double exposure = lighting_.exposure * exposure_gain;
  for (int v = 0; v < camera_.height; ++v)
    for (int u = 0; u < camera_.width; ++u) {
      const cv::Vec3f& c = linear.at<cv::Vec3f>(v, u);
      cv::Vec3b& out = f.rgb.at<cv::Vec3b>(v, u);
      for (int k = 0; k < 3; ++k) out[k] = encodeGamma(c[k] * exposure + noise(rng));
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

WallView wallCalibrationView(double t, double duration) {
  const double phase = 2 * M_PI * t / std::max(1e-6, duration);
  WallView w;
  w.distance_m = 0.8 - 0.3 * std::cos(phase);
  w.tilt_x_rad = 0.25 * std::sin(3 * phase);
  w.tilt_y_rad = 0.25 * std::sin(2 * phase + 0.5);
  return w;
}

void renderWall(const LensCamera& camera, const WallView& wall, cv::Mat& depth_m, cv::Mat& cos_incidence) {
  const Eigen::Vector3d normal = (Eigen::AngleAxisd(wall.tilt_x_rad, Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(wall.tilt_y_rad, Eigen::Vector3d::UnitY()) * Eigen::Vector3d(0, 0, -1));
  const double offset = normal.dot(Eigen::Vector3d(0, 0, wall.distance_m));  // normal . X on the wall
  depth_m.create(camera.height, camera.width, CV_32FC1);
  cos_incidence.create(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d ray = camera.ray(u, v);  // z = 1: its parameter is the range
      const double along = normal.dot(ray);
      const double z = along != 0 ? offset / along : -1;
      const bool hit = std::isfinite(z) && z > 0;
      depth_m.at<float>(v, u) = hit ? float(z) : NAN;
      cos_incidence.at<float>(v, u) = hit ? float(std::abs(along) / ray.norm()) : 0.0f;
    }
}

}  // namespace marvis_sim

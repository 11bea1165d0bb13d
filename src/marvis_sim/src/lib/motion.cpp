#include "marvis_sim/motion.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace marvis_sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Head motion as yaw (about head z), pitch (about head y), roll (about head x) and a
// translation of the head centre in the camera frame.
struct HeadMotion {
  double yaw = 0, pitch = 0, roll = 0;
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();
};

// Smooth 0 -> 1 over [t0, t0 + length] (cosine ramp).
double ramp(double t, double t0, double length) {
  if (t <= t0) return 0;
  if (t >= t0 + length) return 1;
  return 0.5 - 0.5 * std::cos(M_PI * (t - t0) / length);
}

// A seeded sum of slow sinusoids: natural-looking small motion of one degree of freedom.
struct Wobble {
  double amp[3], freq[3], phase[3];
  Wobble(std::mt19937_64& rng, double amplitude) {
    std::uniform_real_distribution<double> f(0.05, 0.35), p(0, 2 * M_PI);
    const double share[3] = {0.6, 0.3, 0.1};
    for (int i = 0; i < 3; ++i) {
      amp[i] = amplitude * share[i];
      freq[i] = f(rng) * (i + 1);
      phase[i] = p(rng);
    }
  }
  double operator()(double t) const {
    double v = 0;
    for (int i = 0; i < 3; ++i) v += amp[i] * (std::sin(2 * M_PI * freq[i] * t + phase[i]) - std::sin(phase[i]));
    return v;
  }
};

struct SmallMotion {
  Wobble yaw, pitch, roll, x, y, z;
  SmallMotion(std::mt19937_64& rng, double scale)
      : yaw(rng, 10 * kDeg * scale),
        pitch(rng, 6 * kDeg * scale),
        roll(rng, 3 * kDeg * scale),
        x(rng, 0.015 * scale),
        y(rng, 0.012 * scale),
        z(rng, 0.010 * scale) {}
  HeadMotion at(double t) const {
    HeadMotion m;
    m.yaw = yaw(t);
    m.pitch = pitch(t);
    m.roll = roll(t);
    m.shift = Eigen::Vector3d(x(t), y(t), z(t));
    return m;
  }
};

HeadMotion scanMotion(double t, double duration) {
  HeadMotion m;
  const double fade = ramp(t, 0, 1.0) * (1 - ramp(t, duration - 1.0, 1.0));
  m.yaw = fade * 40 * kDeg * std::sin(2 * M_PI * t / 7.5);
  m.pitch = fade * 20 * kDeg * std::sin(2 * M_PI * t / 5.0);
  m.shift = Eigen::Vector3d(0.01 * std::sin(2 * M_PI * t / 9.0), 0, 0);
  return m;
}

// Bursts: quick moves away and back (0.4 s each) of 120 mm and 30 deg, alternating axes.
HeadMotion fastBursts(double t) {
  HeadMotion m;
  const double starts[] = {3.0, 7.0, 11.0};
  const Eigen::Vector3d dirs[] = {{1, 0, 0}, {0, 1, 0}, {-0.7, 0, 0.7}};
  const double yaw_sign[] = {1, -1, 1}, pitch_sign[] = {0, 1, -1};
  for (int i = 0; i < 3; ++i) {
    const double out = ramp(t, starts[i], 0.4) - ramp(t, starts[i] + 1.2, 0.4);
    m.shift += out * 0.12 * dirs[i];
    m.yaw += out * 30 * kDeg * yaw_sign[i];
    m.pitch += out * 20 * kDeg * pitch_sign[i];
  }
  return m;
}

Eigen::Isometry3d compose(const Eigen::Isometry3d& neutral, const HeadMotion& m) {
  Eigen::Isometry3d pose = neutral;
  pose.translation() += m.shift;
  pose.linear() = neutral.linear() * (Eigen::AngleAxisd(m.yaw, Eigen::Vector3d::UnitZ()) *
                                      Eigen::AngleAxisd(m.pitch, Eigen::Vector3d::UnitY()) *
                                      Eigen::AngleAxisd(m.roll, Eigen::Vector3d::UnitX()))
                                         .toRotationMatrix();
  return pose;
}

}  // namespace

bool isKnownScript(const std::string& s) {
  return s == "scan" || s == "live" || s == "fast" || s == "occlusion" || s == "leave" || s == "still" ||
         s == "scan_live" || s == "scan_occlusion" || s == "distance";
}

double defaultDuration(const std::string& s) {
  if (s == "scan") return 15;
  if (s == "live") return 20;
  if (s == "fast") return 15;
  if (s == "occlusion") return 12;
  if (s == "leave") return 14;
  if (s == "still") return 3;
  if (s == "scan_live") return 27.5;
  if (s == "scan_occlusion") return 7.5 + 12;
  if (s == "distance") return 20;
  throw std::invalid_argument(
      "unknown motion script '" + s +
      "' (expected scan, live, fast, occlusion, leave, still, scan_live scan_occlusion or distance)");
}

Eigen::Isometry3d neutralPose(double distance_m) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  // Head x (out of the face) towards the camera (-z), head z (up) to image up (-y), head y
  // (patient's left) to image right (+x).
  pose.linear().col(0) = Eigen::Vector3d(0, 0, -1);
  pose.linear().col(1) = Eigen::Vector3d(1, 0, 0);
  pose.linear().col(2) = Eigen::Vector3d(0, -1, 0);
  pose.translation() = Eigen::Vector3d(0, 0, distance_m);
  return pose;
}

Trajectory makeTrajectory(const MotionParams& p) {
  const double duration = p.duration_s > 0 ? p.duration_s : defaultDuration(p.script);
  if (p.fps <= 0) throw std::invalid_argument("fps must be positive");
  std::mt19937_64 rng(p.seed);
  const SmallMotion small(rng, 1.0);
  const SmallMotion gentle(rng, 0.5);
  // `distance` starts at its near end and shifts the head away from there.
  constexpr double kNear = 0.5, kFar = 1.2;
  const Eigen::Isometry3d neutral = neutralPose(p.script == "distance" ? kNear : p.distance_m);
  const int frames = std::max(1, int(std::lround(duration * p.fps)));
  Trajectory out;
  out.reserve(frames);
  for (int i = 0; i < frames; ++i) {
    const double t = i / p.fps;
    HeadMotion m;
    if (p.script == "scan") {
      m = scanMotion(t, duration);
    } else if (p.script == "scan_live" || p.script == "scan_occlusion") {
      // Both parts start and end at the neutral pose, so the joint is smooth.
      m = t < p.scan_s ? scanMotion(t, p.scan_s) : small.at(t - p.scan_s);
    } else if (p.script == "live" || p.script == "occlusion") {
      m = small.at(t);
    } else if (p.script == "fast") {
      m = gentle.at(t);
      const HeadMotion b = fastBursts(t);
      m.yaw += b.yaw;
      m.pitch += b.pitch;
      m.shift += b.shift;
    } else if (p.script == "leave") {
      m = gentle.at(t);
      // Out to the side over 1.5 s from t = 3 s, away for 2 s, back over 1.5 s.
      m.shift.x() += 0.75 * (ramp(t, 3.0, 1.5) - ramp(t, 6.5, 1.5));
    } else if (p.script == "distance") {
      m = gentle.at(t);
      m.shift.z() += (kFar - kNear) * (0.5 - 0.5 * std::cos(2 * M_PI * t / duration));
    } else if (p.script != "still") {
      defaultDuration(p.script);  // throws with the list of scripts
    }
    out.push_back({t, compose(neutral, m)});
  }
  return out;
}

Eigen::Isometry3d interpolatePose(const Trajectory& trajectory, double t) {
  if (trajectory.empty()) throw std::invalid_argument("interpolatePose: empty trajectory");
  if (trajectory.size() == 1) return trajectory.front().camera_from_head;
  // The segment holding t, or the first / last one to extrapolate from.
  auto it = std::upper_bound(trajectory.begin(), trajectory.end(), t,
                             [](double time, const PoseSample& s) { return time < s.time; });
  const std::size_t i = std::clamp<std::size_t>(std::size_t(it - trajectory.begin()), 1, trajectory.size() - 1);
  const PoseSample& a = trajectory[i - 1];
  const PoseSample& b = trajectory[i];
  const double w = (t - a.time) / (b.time - a.time);
  const Eigen::Quaterniond qa(a.camera_from_head.linear()), qb(b.camera_from_head.linear());
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = qa.slerp(w, qb).normalized().toRotationMatrix();
  pose.translation() = (1 - w) * a.camera_from_head.translation() + w * b.camera_from_head.translation();
  return pose;
}

Trajectory loadTrajectory(const std::string& path, double fps) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open trajectory file '" + path + "'");
  Trajectory raw;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    double t, x, y, z, qx, qy, qz, qw;
    if (!(s >> t >> x >> y >> z >> qx >> qy >> qz >> qw))
      throw std::runtime_error(path + ":" + std::to_string(line_no) + ": expected 'time tx ty tz qx qy qz qw'");
    for (double v : {t, x, y, z, qx, qy, qz, qw})
      if (!std::isfinite(v))
        throw std::runtime_error(path + ":" + std::to_string(line_no) + ": a number is not finite");
    const Eigen::Quaterniond q(qw, qx, qy, qz);
    if (!(q.norm() >= 1e-6)) throw std::runtime_error(path + ":" + std::to_string(line_no) + ": zero quaternion");
    PoseSample ps;
    ps.time = t;
    ps.camera_from_head.linear() = q.normalized().toRotationMatrix();
    ps.camera_from_head.translation() = Eigen::Vector3d(x, y, z);
    if (!raw.empty() && t <= raw.back().time)
      throw std::runtime_error(path + ":" + std::to_string(line_no) + ": times must increase");
    raw.push_back(ps);
  }
  if (raw.empty()) throw std::runtime_error("trajectory file '" + path + "' has no poses");
  Trajectory out;
  const double t0 = raw.front().time, span = raw.back().time - t0;
  if (!(fps > 0) || !(span * fps <= kMaxTrajectoryFrames))
    throw std::runtime_error("trajectory file '" + path + "' spans " + std::to_string(span) + " s: more than " +
                             std::to_string(kMaxTrajectoryFrames) + " frames at " + std::to_string(fps) + " Hz");
  std::size_t seg = 0;
  for (int i = 0; i <= int(std::floor(span * fps + 1e-9)); ++i) {
    const double t = t0 + i / fps;
    while (seg + 1 < raw.size() && raw[seg + 1].time < t) ++seg;
    const PoseSample& a = raw[seg];
    const PoseSample& b = raw[std::min(seg + 1, raw.size() - 1)];
    const double w = b.time > a.time ? std::clamp((t - a.time) / (b.time - a.time), 0.0, 1.0) : 0.0;
    PoseSample ps;
    ps.time = i / fps;
    const Eigen::Quaterniond qa(a.camera_from_head.linear()), qb(b.camera_from_head.linear());
    ps.camera_from_head.linear() = qa.slerp(w, qb).toRotationMatrix();
    ps.camera_from_head.translation() =
        (1 - w) * a.camera_from_head.translation() + w * b.camera_from_head.translation();
    out.push_back(ps);
  }
  return out;
}

void saveTrajectory(const Trajectory& trajectory, const std::string& path, double time_offset) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write trajectory file '" + path + "'");
  out << "# timestamp tx ty tz qx qy qz qw: head (patient_head_gt) in camera_rgb_optical_frame\n";
  out.precision(9);
  for (const PoseSample& p : trajectory) {
    const Eigen::Quaterniond q(p.camera_from_head.linear());
    const Eigen::Vector3d t = p.camera_from_head.translation();
    out << std::fixed << p.time + time_offset << ' ' << t.x() << ' ' << t.y() << ' ' << t.z() << ' ' << q.x() << ' '
        << q.y() << ' ' << q.z() << ' ' << q.w() << '\n';
  }
}

double faceAngleToCamera(const Eigen::Isometry3d& camera_from_head) {
  const Eigen::Vector3d forward = camera_from_head.linear().col(0);
  const Eigen::Vector3d to_camera = -camera_from_head.translation().normalized();
  return std::acos(std::clamp(forward.dot(to_camera), -1.0, 1.0)) / kDeg;
}

bool occluderPose(const std::string& script, double t, Eigen::Isometry3d& camera_from_hand, double scan_s) {
  if (script == "scan_occlusion")
    t -= scan_s;
  else if (script != "occlusion")
    return false;
  // Two passes, left to right then right to left, 2.5 s each, 0.45 m from the camera.
  const double passes[][2] = {{3.0, 1.0}, {7.0, -1.0}};
  for (const auto& pass : passes) {
    const double s = (t - pass[0]) / 2.5;
    if (s < 0 || s > 1) continue;
    camera_from_hand = Eigen::Isometry3d::Identity();
    camera_from_hand.translation() = Eigen::Vector3d(pass[1] * (-0.35 + 0.7 * s), 0.02, 0.45);
    camera_from_hand.linear() =
        Eigen::AngleAxisd(0.3 * std::sin(M_PI * s), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return true;
  }
  return false;
}

}  // namespace marvis_sim

#include "marvis_sim/recording.hpp"

#include "marvis_render/volume_io.hpp"
#include "marvis_tracking/camera_tf_layout.hpp"
#include "marvis_tracking/face_detector.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace marvis_sim {

const HeadPreset* findHeadPreset(const std::string& name) {
  // headsq: index space has the face to -y and the crown towards low z (no orientation in
  // its header); chris_t1 carries a proper RAS sform, read as LPS. chris_t1's field of view
  // ends at the nose: 70 mm of tapered extrusion stand in for the jaw and chin. (ch2, the
  // Colin27 MNI box, cuts the face off: it is no preset, and the face check refuses it.)
  static const HeadPreset presets[] = {
      {"headsq", "headsq_64x64x93_u16le.mhd", 500.0f, {"-y", "-z"}},
      {"chris_t1", "chris_t1.nii.gz", 40.0f, {"-y", "+z", 70.0}},
  };
  for (const HeadPreset& p : presets)
    if (p.name == name) return &p;
  return nullptr;
}

ExposureDrift::ExposureDrift(std::uint64_t seed, double duration_s) {
  std::mt19937_64 rng(seed * 0x2545F4914F6CDD1DULL + 77);
  std::uniform_real_distribution<double> phase(0, 2 * M_PI), gap(3.0, 6.0), step(-0.15, 0.15);
  drift_phase_ = phase(rng);
  for (double t = gap(rng); t < duration_s; t += gap(rng)) steps_.push_back({t, std::log1p(step(rng))});
}

double ExposureDrift::gain(double t) const {
  double log_gain = std::log1p(0.06 * std::sin(2 * M_PI * t / drift_period_s_ + drift_phase_));
  for (const auto& [at, change] : steps_) {
    const double s = std::clamp((t - at) / 0.3, 0.0, 1.0);
    log_gain += change * (0.5 - 0.5 * std::cos(M_PI * s));
  }
  return std::exp(log_gain);
}

void applyRealism(const std::string& preset, RecordingConfig& c) {
  const bool real = preset == "real";
  if (!real && preset != "clean")
    throw std::invalid_argument("unknown realism '" + preset + "' (expected clean or real)");
  c.realism.body = real;
  c.realism.colour_time_offset_s = real ? 0.012 : 0.0;
  c.realism.auto_exposure = real;
  c.noise.fixed_pattern_share = real ? 0.35 : 0.0;
  c.noise.banding_share = real ? 0.10 : 0.0;
  // Nicolas Burrus' Kinect v1 RGB calibration, the one most Kinect code reuses.
  c.camera.D = real ? std::array<double, 5>{{0.26451622, -0.83990749, -0.0019922302, 0.0014371996, 0.91192465}}
                    : std::array<double, 5>{{0, 0, 0, 0, 0}};
}

Eigen::Matrix3d bodyFromOptical() {
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d(0, -1, 0);  // optical x (right) = body -y
  R.col(1) = Eigen::Vector3d(0, 0, -1);  // optical y (down)  = body -z
  R.col(2) = Eigen::Vector3d(1, 0, 0);   // optical z (ahead) = body +x
  return R;
}

Eigen::Isometry3d toIsometry(const marvis_tracking::StaticTransform& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(t.translation[0], t.translation[1], t.translation[2]);
  T.linear() = Eigen::Quaterniond(t.rotation_xyzw[3], t.rotation_xyzw[0], t.rotation_xyzw[1], t.rotation_xyzw[2])
                   .toRotationMatrix();
  return T;
}

namespace {

// Pose of `child` in camera_link, chained through depth_capture's static camera frames, so
// that recordings and the live camera share one layout.
Eigen::Isometry3d fromCameraLink(const std::string& child) {
  const auto layout = marvis_tracking::cameraTfLayout("camera");
  std::string frame = child;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  while (frame != "camera_link") {
    auto it = std::find_if(layout.begin(), layout.end(), [&](const auto& t) { return t.child == frame; });
    if (it == layout.end()) throw std::logic_error("camera tf layout has no frame " + frame);
    T = toIsometry(*it) * T;
    frame = it->parent;
  }
  return T;
}

}  // namespace

Rig defaultRig() {
  Rig rig;
  rig.world_from_camera_link = Eigen::Isometry3d::Identity();
  rig.world_from_camera_link.translation() = Eigen::Vector3d(0, 0, 1.2);
  rig.camera_link_from_rgb_optical = fromCameraLink("camera_rgb_optical_frame");
  // The probe webcam stands to the left, turned 35 deg towards the mirror ball and 10 deg down.
  rig.world_from_probe_optical = Eigen::Isometry3d::Identity();
  rig.world_from_probe_optical.translation() = Eigen::Vector3d(0.2, 0.5, 1.1);
  rig.world_from_probe_optical.linear() =
      (Eigen::AngleAxisd(0.61, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.17, Eigen::Vector3d::UnitY()))
          .toRotationMatrix() *
      bodyFromOptical();
  return rig;
}

namespace {

cv::Mat loadPhotoRgb(const std::string& path) {
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error("cannot read face photo '" + path + "'");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

}  // namespace

RecordingGenerator::RecordingGenerator(const RecordingConfig& config) : config_(config), rig_(defaultRig()) {
  head_ = std::make_unique<HeadModel>(marvis_render::readVolume(config.volume_path), config.iso_value, config.anatomy);
  // A face photo pasted on a scalp without a face would make a recording no camera could see.
  if (const FaceCheck face = head_->checkFace(); !face.ok)
    throw std::runtime_error("no face in front of '" + config.volume_path + "' (anterior " + config.anatomy.anterior +
                             ", superior " + config.anatomy.superior + "): " + face.why +
                             ". Check the axes (--anterior, --superior) and that the scan includes the face");
  if (config.face_photo_path.empty()) {
    texture_ = std::make_unique<FaceTexture>();
  } else {
    const cv::Mat photo = loadPhotoRgb(config.face_photo_path);
    marvis_tracking::FaceDetectorParams fp;
    fp.downscale = 1.0;
    marvis_tracking::FaceDetector detector(fp);
    const auto box = detector.detect(photo);
    if (!box) throw std::runtime_error("no face found in photo '" + config.face_photo_path + "'");
    texture_ = std::make_unique<FaceTexture>(photo, *box, head_->noseTip());
  }

  lighting_.environment = marvis_lighting::loadEnvironmentMap(config.environment_path);
  lighting_.sh_world = marvis_lighting::projectToSh(lighting_.environment);
  lighting_.R_world_camera = (rig_.world_from_camera_link * rig_.camera_link_from_rgb_optical).linear();
  if (config.exposure > 0) {
    lighting_.exposure = config.exposure;
  } else {
    // Expose for skin facing the camera: albedo 0.3 (luminance) to about 35 % linear, which
    // leaves headroom for the brighter skin facing the light.
    const Eigen::Vector3d E =
        marvis_lighting::irradiance(lighting_.sh_world, lighting_.R_world_camera * Eigen::Vector3d(0, 0, -1));
    const double lum = 0.2126 * E.x() + 0.7152 * E.y() + 0.0722 * E.z();
    lighting_.exposure = 0.35 / std::max(1e-6, 0.3 * lum / M_PI);
  }
  renderer_ = std::make_unique<SceneRenderer>(config.camera, *head_, *texture_, lighting_);
  if (config.realism.body) renderer_->setBody(config.realism.body_params);

  trajectory_ = config.trajectory_path.empty() ? makeTrajectory(config.motion)
                                               : loadTrajectory(config.trajectory_path, config.motion.fps);

  probe_view_.image_size = config.probe_size;
  probe_view_.centre = Eigen::Vector2d(config.probe_size.width / 2.0, config.probe_size.height / 2.0);
  probe_view_.radius_px = config.probe_radius_px;
  probe_view_.R_env_camera = rig_.world_from_probe_optical.linear();
  probe_linear_ = marvis_lighting::renderMirrorBall(lighting_.environment, probe_view_);
  probe_exposure_ =
      config.probe_exposure > 0 ? config.probe_exposure : 0.18 / std::max(1e-9, lighting_.environment.meanLuminance());
  if (config.noise.enabled && config.noise.hasFixedPattern())
    depth_pattern_ = fixedNoisePattern(cv::Size(config.camera.width, config.camera.height), config.noise);
  if (config.realism.auto_exposure)
    exposure_drift_ =
        std::make_unique<ExposureDrift>(config.motion.seed, trajectory_.empty() ? 0.0 : trajectory_.back().time + 1.0);
}

RecordingGenerator::~RecordingGenerator() = default;

GeneratedFrame RecordingGenerator::frame(std::size_t index) const {
  if (index >= trajectory_.size()) throw std::out_of_range("frame index past the end of the recording");
  const PoseSample& pose = trajectory_[index];
  const std::uint64_t seed = config_.motion.seed * 1000003ULL + index * 7919ULL;
  GeneratedFrame out;
  out.time = pose.time;
  out.camera_from_head = pose.camera_from_head;
  out.rgb_time = pose.time + config_.realism.colour_time_offset_s;
  out.camera_from_head_rgb = pose.camera_from_head;
  out.exposure_gain = exposure_drift_ ? exposure_drift_->gain(out.rgb_time) : 1.0;
  Eigen::Isometry3d hand;
  out.occluder_present = occluderPose(config_.motion.script, pose.time, hand, config_.motion.scan_s);
  RenderedFrame r =
      renderer_->render(pose.camera_from_head, out.occluder_present ? &hand : nullptr, seed, out.exposure_gain);
  KinectNoiseModel noise(config_.noise, seed + 1, depth_pattern_);
  out.depth_mm = noise.apply(r.depth_m, r.cos_incidence);
  out.rgb = r.rgb;
  out.label = r.label;
  out.occluder_rgb = r.occluder;
  if (out.rgb_time != pose.time) {
    // The colour camera's shutter at another instant: the scene rendered again there.
    out.camera_from_head_rgb = interpolatePose(trajectory_, out.rgb_time);
    Eigen::Isometry3d hand_rgb;
    const bool hand_in_rgb = occluderPose(config_.motion.script, out.rgb_time, hand_rgb, config_.motion.scan_s);
    RenderedFrame r_rgb =
        renderer_->render(out.camera_from_head_rgb, hand_in_rgb ? &hand_rgb : nullptr, seed, out.exposure_gain);
    out.rgb = r_rgb.rgb;
    out.occluder_rgb = r_rgb.occluder;
  }
  out.probe_exposure = probe_exposure_;
  if (config_.probe_bracket > 1)
    out.probe_exposure *= std::pow(2.0, -config_.probe_bracket_stops * double(index % config_.probe_bracket));
  out.probe_rgb = marvis_lighting::toLdr8(probe_linear_, out.probe_exposure, 2.2, config_.probe_noise, seed + 2);
  return out;
}

cv::Mat RecordingGenerator::background() const { return renderer_->background(); }

}  // namespace marvis_sim

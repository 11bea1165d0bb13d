// VolumeRenderer: colour image + camera_info in; the volume rendered at the camera's
// intrinsics and at the pose of `volume_frame` from tf out (marvis/render/volume_image rgba8,
// marvis/render/volume_depth 32FC1), and that render composited over the colour image
// (marvis/augmented/image_raw; ~publish_augmented false leaves that to the Compositor, which
// then gets an empty, 0x0, volume image for a colour image without the volume), and latched
// marvis/render/clip_region (the volume's box and the clipping box it keeps). Lighting from marvis/lighting/sh (a
// headlight until one arrives). All rendering lives in the ROS-free library; this adapts topics, tf, parameters.
//
// Every colour image becomes one augmented image. An image waits (in arrival order) until tf
// can place the volume at its stamp, i.e. until the tracker has published the head's pose for
// that frame, or for the depth frame up to ~max_pose_lag (20 ms) before it; when the tracker reports the frame lost,
// when the volume has no placement yet (before registration) or after ~pose_timeout, the colour image is passed on as
// it is. A scale in marvis/registration/status (a generic volume) is applied to the volume's axes. The render is
// exposed like the camera (display.hpp): its gain follows the camera image's brightness where the volume is opaque, and
// it is gamma-encoded before blending.
#include <marvis_lighting/sh_conversions.h>
#include <marvis_msgs/image_msg.h>
#include <marvis_msgs/lazy_inputs.h>
#include <marvis_msgs/node_params.h>
#include <marvis_msgs/camera_info.h>
#include <marvis_msgs/frame_memory.h>
#include <marvis_msgs/stage_diagnostics.h>
#include "marvis_render/display.hpp"
#include "marvis_render/render_setup.hpp"
#include "marvis_render/sh_light.hpp"
#include "marvis_render/volume_io.hpp"

#include <cv_bridge/cv_bridge.h>
#include <dynamic_reconfigure/server.h>
#include <image_transport/image_transport.h>
#include <marvis_msgs/RegistrationStatus.h>
#include <marvis_msgs/SphericalHarmonics.h>
#include <marvis_msgs/stage_timing.h>
#include <marvis_msgs/TrackingStatus.h>
#include <marvis_render/VolumeRendererConfig.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/package.h>
#include <ros/ros.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_ros/static_transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>
#include <visualization_msgs/MarkerArray.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <set>
#include <memory>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

namespace marvis_render {

class VolumeRendererNodelet : public nodelet::Nodelet {
 public:
  ~VolumeRendererNodelet() override {
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      stopping_ = true;
    }
    queue_cv_.notify_all();
    if (render_thread_.joinable()) render_thread_.join();
    if (tf_listener_connected_) tf_buffer_._removeTransformsChangedListener(tf_changed_);
  }

 private:
  struct Pending {
    sensor_msgs::ImageConstPtr image;
    sensor_msgs::CameraInfoConstPtr info;
    ros::WallTime arrived;
  };

  void onInit() override {
    marvis_msgs::keepFreedMemoryForReuse();
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(
        nh, pnh, getName(), "rendering", marvis_msgs::StageDiagnosticsLimits::videoStage(100));
    marvis_msgs::NodeParams params(pnh);
    VolumeReadOptions volume_options;
    const std::string volume_path = params.get("volume", "");
    params.read("series_uid", volume_options.series_uid, std::string());  // a DICOM folder's series; empty: the largest
    const double value_offset = params.get("value_offset", 0.0);
    params.read("presets_dir", presets_dir_, ros::package::getPath("marvis_render") + "/transfer_functions");
    params.read("volume_frame", volume_frame_, std::string("medical_volume"));
    params.read("head_frame", head_frame_, std::string("patient_head"));
    params.read("publish_placement", publish_placement_, false);
    params.read("publish_augmented", publish_augmented_, true);
    params.read("pose_timeout", pose_timeout_, 0.15);
    params.read("max_pose_lag", max_pose_lag_, 0.02);
    params.read("queue_size", queue_size_, 8);
    params.read("snapshot_dir", snapshot_dir_, std::string());  // write every snapshot_every-th augmented frame
    params.read("snapshot_every", snapshot_every_, 30);
    params.notEmpty("volume", volume_path);
    params.require(std::isfinite(value_offset), "~value_offset must be finite");
    params.notEmpty("volume_frame", volume_frame_);
    params.notEmpty("head_frame", head_frame_);
    params.atLeast("pose_timeout", pose_timeout_, 0);
    params.atLeast("max_pose_lag", max_pose_lag_, 0);
    params.atLeast("queue_size", queue_size_, 1);
    params.atLeast("snapshot_every", snapshot_every_, 0);
    if (!params.accept(getName(), diagnostics_.get())) return;
    try {
      volume_ = readVolume(volume_path, volume_options);
      if (value_offset != 0)
        for (float& v : volume_.data) v += float(value_offset);
      caster_ = std::make_unique<RayCaster>(volume_);
      NODELET_INFO("volume_renderer: %s, %d x %d x %d voxels", volume_.description.c_str(), volume_.size.x(),
                   volume_.size.y(), volume_.size.z());
    } catch (const std::exception& e) {
      NODELET_FATAL("volume_renderer: cannot load the volume: %s; not rendering", e.what());
      diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::ERROR,
                             std::string("cannot load the volume: ") + e.what());
      return;
    }
    if (publish_placement_) {
      // No registration in this graph: the volume's frame is the head's.
      geometry_msgs::TransformStamped t;
      t.header.stamp = ros::Time::now();
      t.header.frame_id = head_frame_;
      t.child_frame_id = volume_frame_;
      t.transform.rotation.w = 1;
      static_broadcaster_ = std::make_unique<tf2_ros::StaticTransformBroadcaster>();
      static_broadcaster_->sendTransform(t);
    }
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(tf_buffer_);
    tf_changed_ = tf_buffer_._addTransformsChangedListener([this] { queue_cv_.notify_all(); });
    tf_listener_connected_ = true;
    it_ = std::make_unique<image_transport::ImageTransport>(nh);
    // The colour camera only while someone (the compositor, rviz, a recorder) takes a render,
    // or while snapshots are written.
    lazy_ = std::make_unique<marvis_msgs::LazyInputs>(
        getName(),
        [this] {
          return !snapshot_dir_.empty() || image_pub_.getNumSubscribers() + depth_pub_.getNumSubscribers() +
                                                   (publish_augmented_ ? augmented_pub_.getNumSubscribers() : 0) >
                                               0;
        },
        [this] {
          camera_sub_ = it_->subscribeCamera("camera/rgb/image_rect_color", 2, &VolumeRendererNodelet::onImage, this);
        },
        [this] { camera_sub_.shutdown(); });
    {
      auto hold = lazy_->hold();
      image_pub_ = it_->advertise("marvis/render/volume_image", 1, lazy_->imageCallback(), lazy_->imageCallback());
      depth_pub_ = it_->advertise("marvis/render/volume_depth", 1, lazy_->imageCallback(), lazy_->imageCallback());
      augmented_pub_ = it_->advertise("marvis/augmented/image_raw", 2, lazy_->imageCallback(), lazy_->imageCallback());
    }
    timing_pub_ = nh.advertise<marvis_msgs::StageTiming>("marvis/timing", 10);
    clip_region_pub_ = nh.advertise<visualization_msgs::MarkerArray>("marvis/render/clip_region", 1, true);
    sh_sub_ = nh.subscribe("marvis/lighting/sh", 2, &VolumeRendererNodelet::onSh, this);
    status_sub_ = nh.subscribe("marvis/tracking/status", 10, &VolumeRendererNodelet::onTrackingStatus, this);
    registration_sub_ = nh.subscribe("marvis/registration/status", 1, &VolumeRendererNodelet::onRegistration, this);
    reconfigure_ = std::make_unique<dynamic_reconfigure::Server<VolumeRendererConfig>>(config_mutex_, pnh);
    reconfigure_->setCallback([this](VolumeRendererConfig& c, uint32_t) { onReconfigure(c); });
    render_thread_ = std::thread([this] { renderLoop(); });
    lazy_->update();
  }

  void onReconfigure(VolumeRendererConfig& c) {
    std::lock_guard<std::mutex> lock(render_mutex_);
    RenderOptions o;
    try {
      applyModeName(c.mode, o);
      const std::string preset = c.preset.empty() ? defaultPreset(volume_) : c.preset;
      // Re-read on every change, so that an edited file takes effect with any reconfigure.
      const TransferFunction tf = readTransferFunction(presetFile(presets_dir_, preset));
      const std::string text = formatTransferFunction(tf);
      if (text != preset_text_) {
        caster_->setTransferFunction(tf);
        tf_ = tf;
        preset_iso_ = float(tf.absolute(caster_->minValue(), caster_->maxValue()).iso);
        preset_text_ = text;
        NODELET_INFO("volume_renderer: transfer function %s", tf.name.c_str());
      }
    } catch (const std::exception& e) {
      NODELET_ERROR("volume_renderer: %s; keeping the previous settings", e.what());
      return;
    }
    o.step_mm = c.step_mm;
    o.iso_value = c.use_preset_iso ? preset_iso_ : float(c.iso_value);
    o.kappa_t = float(c.kappa_t);
    o.kappa_s = float(c.kappa_s);
    o.tricubic = c.tricubic;
    o.jitter = c.jitter;
    o.empty_space_skipping = c.empty_space_skipping;
    o.early_termination = c.early_termination;
    o.adaptive = c.adaptive;
    o.clip_box = c.clip_box;
    o.clip_min = Eigen::Vector3d(c.clip_min_x, c.clip_min_y, c.clip_min_z);
    o.clip_max = Eigen::Vector3d(c.clip_max_x, c.clip_max_y, c.clip_max_z);
    o.occlude_clipped_interior = c.occlude_clipped_interior;
    o.threads = c.threads;
    options_ = o;
    publishClipRegion();
    light_exposure_ = c.light_exposure;
    match_exposure_ = c.match_camera_exposure;
    display_.gamma = float(c.display_gamma);
    if (!match_exposure_) display_.gain = float(c.exposure_gain);
    configured_ = true;
  }

  // The volume's box and the box the renderer keeps (the whole volume without clipping),
  // latched, in volume_frame_ (markers ns "volume_box" and "kept_box"): the tracker casts the
  // model's clipped region from them for VB-MRI (Algorithm 4), rviz shows them.
  void publishClipRegion() {  // render_mutex_ held
    Volume grid;              // the geometry of the caster's (scaled) volume, without its samples
    grid.size = volume_.size;
    grid.spacing = volume_.spacing;
    scaleAxes(grid, scale_);
    visualization_msgs::MarkerArray markers;
    auto add = [&](const char* ns, const PhysicalBox& box, float r, float g, float b, float a) {
      visualization_msgs::Marker m;
      m.header.frame_id = volume_frame_;
      m.header.stamp = ros::Time::now();
      m.ns = ns;
      m.type = visualization_msgs::Marker::CUBE;
      m.action = visualization_msgs::Marker::ADD;
      m.pose.position.x = box.centre_m.x(), m.pose.position.y = box.centre_m.y(), m.pose.position.z = box.centre_m.z();
      const Eigen::Quaterniond q(box.axes);
      m.pose.orientation.w = q.w(), m.pose.orientation.x = q.x(), m.pose.orientation.y = q.y(),
      m.pose.orientation.z = q.z();
      m.scale.x = 2 * box.half_m.x(), m.scale.y = 2 * box.half_m.y(), m.scale.z = 2 * box.half_m.z();
      m.color.r = r, m.color.g = g, m.color.b = b, m.color.a = a;
      markers.markers.push_back(m);
    };
    add("volume_box", physicalBox(grid, Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()), 0.6f, 0.6f, 0.6f, 0.1f);
    add("kept_box",
        options_.clip_box ? physicalBox(grid, options_.clip_min, options_.clip_max)
                          : physicalBox(grid, Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()),
        0.2f, 0.8f, 0.3f, 0.2f);
    clip_region_pub_.publish(markers);
  }

  void onSh(const marvis_msgs::SphericalHarmonics::ConstPtr& msg) {
    marvis_lighting::ShEstimate e;
    try {
      e = marvis_lighting::shFromMsg(*msg);
    } catch (const std::invalid_argument& error) {  // the last good light stays
      NODELET_WARN_THROTTLE(5.0, "volume_renderer: lighting ignored: %s", error.what());
      diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN, std::string("lighting ignored: ") + error.what());
      return;
    }
    std::lock_guard<std::mutex> lock(light_mutex_);
    sh_ = e.sh;
    dominant_ = e.dominant;
    sh_frame_ = msg->header.frame_id;
    have_sh_ = true;
  }

  // Frames the tracker lost have no pose: their images need not wait for one.
  void onTrackingStatus(const marvis_msgs::TrackingStatusConstPtr& s) {
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      if (s->state == marvis_msgs::TrackingStatus::LOST) lost_.insert(s->header.stamp);
      while (lost_.size() > 64) lost_.erase(lost_.begin());
    }
    queue_cv_.notify_all();
  }

  // A generic volume is scaled along its own axes: the caster gets the scaled geometry.
  // The loaded volume's placement with a generic volume's scale along its axes.
  void scaleAxes(Volume& v, const Eigen::Vector3d& scale) const {
    v.direction = scale.asDiagonal() * volume_.direction;
    v.origin = scale.cwiseProduct(volume_.origin);
  }

  void onRegistration(const marvis_msgs::RegistrationStatusConstPtr& s) {
    const Eigen::Vector3d scale(s->scale.x, s->scale.y, s->scale.z);
    if (!(scale.minCoeff() > 0) || !scale.allFinite()) return;
    std::lock_guard<std::mutex> lock(render_mutex_);
    if ((scale - scale_).cwiseAbs().maxCoeff() < 1e-6 || !caster_) return;
    Volume scaled = volume_;
    scaleAxes(scaled, scale);
    caster_ = std::make_unique<RayCaster>(scaled);
    if (!preset_text_.empty()) caster_->setTransferFunction(tf_);
    scale_ = scale;
    publishClipRegion();
    NODELET_INFO("volume_renderer: the volume is scaled by %.3f %.3f %.3f along its axes", scale.x(), scale.y(),
                 scale.z());
  }

  // The SH light in the camera's frame (rotated with tf when the estimate is in another).
  bool currentLight(const std::string& camera_frame, const ros::Time& stamp, SceneLight& light) {
    std::lock_guard<std::mutex> lock(light_mutex_);
    if (!have_sh_) return false;
    marvis_lighting::ShCoefficients sh = sh_;
    marvis_lighting::DominantLight dominant = dominant_;
    if (!sh_frame_.empty() && sh_frame_ != camera_frame) {
      try {
        const Eigen::Matrix3d R_sh_camera =
            tf2::transformToEigen(tf_buffer_.lookupTransform(sh_frame_, camera_frame, stamp, ros::Duration(0)))
                .linear();
        sh = marvis_lighting::rotated(sh, R_sh_camera);
        dominant.direction = R_sh_camera.transpose() * dominant.direction;
      } catch (const tf2::TransformException& e) {
        NODELET_WARN_THROTTLE(2.0, "volume_renderer: lighting frame %s: %s; headlight", sh_frame_.c_str(), e.what());
        return false;
      }
    }
    light = sceneLightFromSh(sh, dominant, light_exposure_);
    return true;
  }

  void onImage(const sensor_msgs::ImageConstPtr& image, const sensor_msgs::CameraInfoConstPtr& info) {
    diagnostics_->input();
    if (!configured_) return void(diagnostics_->dropped("no volume loaded (see the error above)"));
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      pending_.push_back({image, info, ros::WallTime::now()});
    }
    queue_cv_.notify_all();
  }

  // --- the render thread ---------------------------------------------------------------------------

  enum class Readiness { Wait, Render, PassOn };

  // The volume's placement for an image: at its stamp, or the head's latest pose when that is
  // at most ~max_pose_lag older (the colour camera exposes some 12 ms after the depth camera
  // whose frame the pose is for: waiting for the next one would cost a frame of latency).
  bool placementFor(const std_msgs::Header& image, Eigen::Isometry3d& camera_from_volume) {
    try {
      if (tf_buffer_.canTransform(image.frame_id, volume_frame_, image.stamp)) {
        camera_from_volume =
            tf2::transformToEigen(tf_buffer_.lookupTransform(image.frame_id, volume_frame_, image.stamp));
        return true;
      }
      if (!(max_pose_lag_ > 0) || !tf_buffer_.canTransform(image.frame_id, volume_frame_, ros::Time(0))) return false;
      const geometry_msgs::TransformStamped latest =
          tf_buffer_.lookupTransform(image.frame_id, volume_frame_, ros::Time(0));
      const double lag = (image.stamp - latest.header.stamp).toSec();
      if (lag < 0 || lag > max_pose_lag_) return false;
      camera_from_volume = tf2::transformToEigen(latest);
      return true;
    } catch (const tf2::TransformException&) {
      return false;
    }
  }

  // Whether the tracker lost the frame this image goes with (its stamp, or up to
  // ~max_pose_lag before it). Caller holds queue_mutex_.
  bool lostFor(const ros::Time& stamp) const {
    const auto it = lost_.lower_bound(stamp - ros::Duration(std::max(0.0, max_pose_lag_)));
    return it != lost_.end() && *it <= stamp;
  }

  // Caller holds queue_mutex_.
  Readiness readiness(const Pending& p, std::string& why) {
    const std::string& frame = p.image->header.frame_id;
    Eigen::Isometry3d placement;
    if (placementFor(p.image->header, placement)) return Readiness::Render;
    if (!tf_buffer_.canTransform(frame, volume_frame_, ros::Time(0))) {
      why = "the volume has no placement yet (" + volume_frame_ + " not connected to " + frame +
            " on tf: waiting for the tracker and the registration)";
      return Readiness::PassOn;
    }
    if (lostFor(p.image->header.stamp)) {
      why = "the tracker lost the head in this frame";
      return Readiness::PassOn;
    }
    if ((ros::WallTime::now() - p.arrived).toSec() > pose_timeout_) {
      why = "no head pose for this frame within " + std::to_string(int(pose_timeout_ * 1000)) + " ms";
      return Readiness::PassOn;
    }
    if (int(pending_.size()) > queue_size_) {
      why = "the render queue is full";
      return Readiness::PassOn;
    }
    return Readiness::Wait;
  }

  // Caller holds queue_mutex_. How many pending images a newer one supersedes: those before
  // the newest that can be placed now. Rendering them first would only add their render time
  // to the latency of every later frame (a live overlay shows the newest pose, never a backlog).
  std::size_t superseded() {
    Eigen::Isometry3d placement;
    for (std::size_t i = pending_.size(); i-- > 1;)
      if (placementFor(pending_[i].image->header, placement)) return i;
    return 0;
  }

  void renderLoop() {
    std::unique_lock<std::mutex> lock(queue_mutex_);
    while (!stopping_) {
      if (pending_.empty()) {
        queue_cv_.wait(lock);
        continue;
      }
      if (const std::size_t skipped = superseded()) {
        pending_.erase(pending_.begin(), pending_.begin() + long(skipped));
        diagnostics_->superseded(skipped, "rendering");
      }
      std::string why;
      const Readiness r = readiness(pending_.front(), why);
      if (r == Readiness::Wait) {
        queue_cv_.wait_for(lock, std::chrono::milliseconds(5));
        continue;
      }
      const Pending p = pending_.front();
      pending_.pop_front();
      lock.unlock();
      if (r == Readiness::Render)
        render(p);
      else
        passOn(p, why);
      lock.lock();
    }
  }

  // The colour image as it is: the user sees the patient even without a placement.
  void passOn(const Pending& p, const std::string& why) {
    NODELET_WARN_THROTTLE(5.0, "volume_renderer: augmented image without the volume: %s", why.c_str());
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN, "images without the volume: " + why);
    cv::Mat colour;
    try {
      colour = marvis_msgs::imageFromMsg(p.image, sensor_msgs::image_encodings::RGB8);
    } catch (const std::invalid_argument& e) {
      NODELET_WARN_THROTTLE(2.0, "volume_renderer: colour image: %s", e.what());
      return void(diagnostics_->dropped(std::string("colour image: ") + e.what()));
    }
    diagnostics_->output(p.image->header.stamp);
    if (publish_augmented_)
      augmented_pub_.publish(
          cv_bridge::CvImage(p.image->header, sensor_msgs::image_encodings::RGB8, colour).toImageMsg());
    // The compositor pairs every colour image with a volume image: a 0x0 one says "no volume".
    if (image_pub_.getNumSubscribers() > 0)
      image_pub_.publish(
          cv_bridge::CvImage(p.image->header, sensor_msgs::image_encodings::RGBA8, cv::Mat()).toImageMsg());
    if (depth_pub_.getNumSubscribers() > 0)
      depth_pub_.publish(
          cv_bridge::CvImage(p.image->header, sensor_msgs::image_encodings::TYPE_32FC1, cv::Mat()).toImageMsg());
  }

  void render(const Pending& p) {
    const auto t0 = std::chrono::steady_clock::now();
    const ros::Time started = ros::Time::now();
    const sensor_msgs::Image& image = *p.image;
    cv::Mat colour;
    try {
      colour = marvis_msgs::imageFromMsg(p.image, sensor_msgs::image_encodings::RGB8);
    } catch (const std::invalid_argument& e) {
      NODELET_WARN_THROTTLE(2.0, "volume_renderer: colour image: %s", e.what());
      return void(diagnostics_->dropped(std::string("colour image: ") + e.what()));
    }
    const PinholeCamera camera = marvis_msgs::rectifiedCamera(*p.info);  // the rectified image's camera
    if (camera.width != colour.cols || camera.height != colour.rows || !camera.valid()) {
      NODELET_WARN_THROTTLE(2.0,
                            "volume_renderer: camera_info (%dx%d, fx %.1f) does not match the image (%dx%d): "
                            "passed on without the volume",
                            camera.width, camera.height, camera.fx, colour.cols, colour.rows);
      passOn(p, "camera_info does not match the image");
      return;
    }
    Eigen::Isometry3d camera_from_volume;
    if (!placementFor(image.header, camera_from_volume)) {
      passOn(p, "no placement of the volume for this image on tf");
      return;
    }
    std::lock_guard<std::mutex> lock(render_mutex_);
    SceneLight light;
    caster_->setLight(currentLight(image.header.frame_id, image.header.stamp, light) ? light : SceneLight::headlight());
    RenderOptions options = options_;
    options.jitter_seed = image.header.seq;
    try {
      caster_->render(camera, camera_from_volume, options, result_);
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(2.0, "volume_renderer: %s", e.what());
      passOn(p, e.what());
      return;
    }
    const auto t1 = std::chrono::steady_clock::now();
    if (match_exposure_) display_.gain = exposure_.update(exposureMatchingGain(result_.rgba, colour, display_.gamma));
    cv::Mat augmented;
    if (publish_augmented_) {
      compositeOver(result_.rgba, colour, display_, augmented);
      augmented_pub_.publish(
          cv_bridge::CvImage(image.header, sensor_msgs::image_encodings::RGB8, augmented).toImageMsg());
    }
    const auto t2 = std::chrono::steady_clock::now();
    if (image_pub_.getNumSubscribers() > 0)
      image_pub_.publish(
          cv_bridge::CvImage(image.header, sensor_msgs::image_encodings::RGBA8, toDisplayRgba8(result_.rgba, display_))
              .toImageMsg());
    if (depth_pub_.getNumSubscribers() > 0)
      depth_pub_.publish(
          cv_bridge::CvImage(image.header, sensor_msgs::image_encodings::TYPE_32FC1, result_.depth).toImageMsg());
    diagnostics_->output(image.header.stamp);
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::OK, "rendering the volume at the tracked pose");
    timing_pub_.publish(marvis_msgs::stageTiming(image.header, "rendering", started,
                                                 std::chrono::duration<double, std::milli>(t1 - t0).count()));
    if (publish_augmented_)
      timing_pub_.publish(marvis_msgs::stageTiming(
          image.header, "blending", started + ros::Duration(std::chrono::duration<double>(t1 - t0).count()),
          std::chrono::duration<double, std::milli>(t2 - t1).count()));
    if (publish_augmented_ && !snapshot_dir_.empty() && snapshot_every_ > 0 && frames_ % snapshot_every_ == 0) {
      cv::Mat bgr;
      cv::cvtColor(augmented, bgr, cv::COLOR_RGB2BGR);
      char name[64];
      std::snprintf(name, sizeof name, "/augmented_%04d.png", frames_);
      if (!cv::imwrite(snapshot_dir_ + name, bgr))
        NODELET_WARN_ONCE("volume_renderer: cannot write %s", (snapshot_dir_ + name).c_str());
    }
    if (++frames_ % 300 == 0)
      NODELET_INFO("volume_renderer: %d frames rendered, %.1f ms render + %.1f ms blend, exposure gain %.2f", frames_,
                   std::chrono::duration<double, std::milli>(t1 - t0).count(),
                   std::chrono::duration<double, std::milli>(t2 - t1).count(), display_.gain);
  }

  Volume volume_;  // as loaded; scaled copies go to the caster
  std::unique_ptr<RayCaster> caster_;
  TransferFunction tf_;
  Eigen::Vector3d scale_ = Eigen::Vector3d::Ones();
  RenderOptions options_;
  RenderResult result_;
  DisplayMapping display_;
  ExposureMatcher exposure_;
  bool match_exposure_ = true;
  std::string presets_dir_, volume_frame_, head_frame_, preset_text_;
  float preset_iso_ = 0;
  bool publish_placement_ = false;
  bool publish_augmented_ = true;  // false: the Compositor publishes marvis/augmented/image_raw
  std::atomic<bool> configured_{false};
  double pose_timeout_ = 0.15, max_pose_lag_ = 0.02, light_exposure_ = 0.0;
  int queue_size_ = 8;
  std::string snapshot_dir_;
  int snapshot_every_ = 30, frames_ = 0;  // frames_: rendered so far
  std::mutex render_mutex_, light_mutex_;
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  boost::recursive_mutex config_mutex_;
  marvis_lighting::ShCoefficients sh_;
  marvis_lighting::DominantLight dominant_;
  std::string sh_frame_;
  bool have_sh_ = false;

  std::mutex queue_mutex_;  // the pending images, the lost stamps, stopping_
  std::condition_variable queue_cv_;
  std::deque<Pending> pending_;
  std::set<ros::Time> lost_;  // recent frames the tracker lost
  bool stopping_ = false;
  std::thread render_thread_;

  tf2_ros::Buffer tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  boost::signals2::connection tf_changed_;
  bool tf_listener_connected_ = false;
  std::unique_ptr<tf2_ros::StaticTransformBroadcaster> static_broadcaster_;
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::CameraSubscriber camera_sub_;
  image_transport::Publisher image_pub_, depth_pub_, augmented_pub_;
  std::unique_ptr<marvis_msgs::LazyInputs> lazy_;  // uses camera_sub_ and the publishers
  ros::Publisher timing_pub_, clip_region_pub_;
  ros::Subscriber sh_sub_, status_sub_, registration_sub_;
  std::unique_ptr<dynamic_reconfigure::Server<VolumeRendererConfig>> reconfigure_;
};

}  // namespace marvis_render

PLUGINLIB_EXPORT_CLASS(marvis_render::VolumeRendererNodelet, nodelet::Nodelet)

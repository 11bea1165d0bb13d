// Compositor: the volume render composited over the camera image with a focus + context
// technique (compositing.hpp), and occluders in front of the patient (a hand, an instrument)
// shown as they are. In:
//   camera/rgb/image_rect_color + camera_info   the colour image and its rectified camera (P)
//   marvis/render/volume_image (rgba8), marvis/render/volume_depth (32FC1)   the renderer's
//       output, stamped like the colour image (0x0 when it had no volume for it)
//   camera/depth_registered/image_rect   the live depth frames just before and after the colour
//       image's stamp (within 2 ~max_stamp_gap; the occluder is placed between them), or the
//       nearest one, and marvis/reference/depth (32FC1) the model's depth at the tracked pose
//       of each (the nearest within ~max_reference_age)
//   marvis/background/image (rgb8, latched)   BackgroundCapture's, or a recording's
//   marvis/reference/clipped_mask (mono8)     VB-MRI's subtraction mask: where the model's surface
//       was clipped away (the tracker's Algorithm 4), at the pose of the live depth frame
//   /clicked_point (~clicked_point_topic)     CAM's focus, held on the patient's head frame
// Out: marvis/augmented/image_raw (rgb8), marvis/augmented/occlusion_mask (mono8),
// marvis/augmented/beta (mono8: the real image's weight, 255 = the camera), marvis/timing.
// Technique and every parameter in dynamic_reconfigure (cfg/Compositor.cfg). A frame the
// technique cannot composite (no background yet, a bad image) is published as the plain
// blend, with the reason in the log.
#include "marvis_render/compositing.hpp"

#include <cv_bridge/cv_bridge.h>
#include <dynamic_reconfigure/server.h>
#include <geometry_msgs/PointStamped.h>
#include <image_transport/image_transport.h>
#include <marvis_msgs/image_msg.h>
#include <marvis_msgs/lazy_inputs.h>
#include <marvis_msgs/node_params.h>
#include <marvis_msgs/camera_info.h>
#include <marvis_msgs/depth_image.h>
#include <marvis_msgs/stage_diagnostics.h>
#include <marvis_msgs/stage_timing.h>
#include <marvis_render/CompositorConfig.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_ros/transform_listener.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <array>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <mutex>
#include <thread>

namespace marvis_render {
namespace enc = sensor_msgs::image_encodings;

class CompositorNodelet : public nodelet::Nodelet {
 private:
  // Images held while their partners are on the way: the render lags the camera by the
  // tracker's and the renderer's time (several frames on a loaded machine), 3 s at 30 Hz.
  static constexpr std::size_t kMaxWaiting = 90;

  struct Colour {
    sensor_msgs::ImageConstPtr image;
    sensor_msgs::CameraInfoConstPtr info;
  };
  // The images one colour image is composited with (any may be missing but the volume's).
  struct Partners {
    sensor_msgs::ImageConstPtr volume, volume_depth, subtraction;
    sensor_msgs::ImageConstPtr live, reference;              // the depth frame at or before the colour image
    sensor_msgs::ImageConstPtr live_after, reference_after;  // and the one after it, when both are here
  };

  ~CompositorNodelet() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    arrived_.notify_all();
    if (worker_.joinable()) worker_.join();
  }

  void onInit() override {
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(
        nh, pnh, getName(), "compositing", marvis_msgs::StageDiagnosticsLimits::videoStage(100));
    marvis_msgs::NodeParams params(pnh);
    params.read("head_frame", head_frame_, std::string("patient_head"));
    params.read("max_stamp_gap", max_stamp_gap_, 0.02);
    params.read("max_reference_age", max_reference_age_, 0.1);
    params.read("snapshot_dir", snapshot_dir_, std::string());
    params.read("snapshot_every", snapshot_every_, 30);
    params.read("snapshot_techniques", snapshot_techniques_, false);
    // make demo: the technique changes every ~cycle_every frames, named in the image, so that
    // one video shows them all (0: the configured technique, unlabelled).
    params.read("cycle_every", cycle_every_, 0);
    const std::string clicked_topic = params.get("clicked_point_topic", "/clicked_point");
    params.notEmpty("head_frame", head_frame_);
    params.atLeast("max_stamp_gap", max_stamp_gap_, 0);
    params.positive("max_reference_age", max_reference_age_);
    params.atLeast("snapshot_every", snapshot_every_, 0);
    params.atLeast("cycle_every", cycle_every_, 0);
    if (!snapshot_dir_.empty()) {  // a folder named for the first time is made
      std::error_code error;
      std::filesystem::create_directories(snapshot_dir_, error);
      if (error)
        NODELET_ERROR("compositor: cannot make the snapshot folder %s (%s): no snapshots", snapshot_dir_.c_str(),
                      error.message().c_str());
    }
    if (!params.accept(getName(), diagnostics_.get())) return;
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(tf_buffer_);
    it_ = std::make_unique<image_transport::ImageTransport>(nh);
    // The images only while someone takes the augmented image, its mask or beta, or while
    // snapshots are written.
    lazy_ = std::make_unique<marvis_msgs::LazyInputs>(
        getName(),
        [this] {
          return !snapshot_dir_.empty() || augmented_pub_.getNumSubscribers() + occlusion_pub_.getNumSubscribers() +
                                                   beta_pub_.getNumSubscribers() >
                                               0;
        },
        [this] {
          colour_sub_ = it_->subscribeCamera("camera/rgb/image_rect_color", 8, &CompositorNodelet::onColour, this);
          volume_sub_ = it_->subscribe("marvis/render/volume_image", 8, &CompositorNodelet::onVolume, this);
          volume_depth_sub_ = it_->subscribe("marvis/render/volume_depth", 8, &CompositorNodelet::onVolumeDepth, this);
          reference_sub_ = it_->subscribe("marvis/reference/depth", 8, &CompositorNodelet::onReference, this);
          live_sub_ = it_->subscribe("camera/depth_registered/image_rect", 8, &CompositorNodelet::onLive, this);
        },
        [this] {
          for (image_transport::Subscriber* s : {&volume_sub_, &volume_depth_sub_, &reference_sub_, &live_sub_})
            s->shutdown();
          colour_sub_.shutdown();
        });
    {
      auto hold = lazy_->hold();
      // A slow subscriber (a remote rviz, a recorder, a test in Python) gets a few frames of slack.
      augmented_pub_ = it_->advertise("marvis/augmented/image_raw", 10, lazy_->imageCallback(), lazy_->imageCallback());
      occlusion_pub_ =
          it_->advertise("marvis/augmented/occlusion_mask", 2, lazy_->imageCallback(), lazy_->imageCallback());
      beta_pub_ = it_->advertise("marvis/augmented/beta", 2, lazy_->imageCallback(), lazy_->imageCallback());
    }
    timing_pub_ = nh.advertise<marvis_msgs::StageTiming>("marvis/timing", 10);
    reconfigure_ = std::make_unique<dynamic_reconfigure::Server<CompositorConfig>>(config_mutex_, pnh);
    reconfigure_->setCallback([this](CompositorConfig& c, uint32_t) { onReconfigure(c); });
    worker_ = std::thread([this] { composeLoop(); });
    lazy_->update();
    background_sub_ = it_->subscribe("marvis/background/image", 1, &CompositorNodelet::onBackground, this);
    updateSubtractionSubscription();
    clicked_sub_ = nh.subscribe(clicked_topic, 1, &CompositorNodelet::onClickedPoint, this);
    NODELET_INFO("compositor: technique %s; waiting for the renderer's volume images",
                 techniqueName(params_.technique));
  }

  void onReconfigure(CompositorConfig& c) {
    std::lock_guard<std::mutex> lock(mutex_);
    try {
      params_.technique = techniqueFromName(c.technique);
    } catch (const std::invalid_argument& e) {
      NODELET_ERROR("compositor: %s; keeping %s", e.what(), techniqueName(params_.technique));
      c.technique = techniqueName(params_.technique);
    }
    OcclusionParams& o = params_.occlusion;
    o.enabled = c.occlusion;
    o.margin_m = c.occlusion_margin_m;
    o.open_px = c.occlusion_open_px;
    o.close_px = c.occlusion_close_px;
    o.min_area_px = c.occlusion_min_area_px;
    o.grow_px = c.occlusion_grow_px;
    CamParams& cam = params_.cam;
    cam.radius_m = c.focus_radius_m;
    cam.falloff_exponent = c.falloff_exponent;
    cam.curvature_scale_m = c.curvature_scale_m;
    cam.incidence_weight = c.incidence_weight;
    if (c.focus_on_line_of_sight) focus_in_head_.reset();
    SmoothContourParams& sc = params_.contours;
    sc.threshold = c.contour_threshold;
    sc.order = c.contour_order;
    sc.sigma_px = c.contour_sigma_px;
    sc.w_c = c.w_c;
    sc.with_falloff = c.contours_with_falloff;
    params_.background.w_gray_level = c.w_gray_level;
    params_.background.dilate_px = c.background_dilate_px;
    config_ = c;
    if (it_) updateSubtractionSubscription();
    NODELET_INFO("compositor: technique %s", techniqueName(params_.technique));
  }

  // The tracker casts the clipped model only while someone listens: only VB-MRI (also when
  // cycling through the techniques or drawing them all) needs it.
  void updateSubtractionSubscription() {
    const bool needed =
        params_.technique == Technique::VisibleBackgroundMri || cycle_every_ > 0 || snapshot_techniques_;
    if (needed && !subtraction_sub_)
      subtraction_sub_ = it_->subscribe("marvis/reference/clipped_mask", 4, &CompositorNodelet::onSubtraction, this);
    else if (!needed && subtraction_sub_)
      subtraction_sub_.shutdown();
  }

  // A point clicked in rviz becomes CAM's focus, fixed on the head so that it moves with it.
  void onClickedPoint(const geometry_msgs::PointStampedConstPtr& point) {
    Eigen::Vector3d p(point->point.x, point->point.y, point->point.z);
    try {
      const Eigen::Isometry3d head_from_frame = tf2::transformToEigen(
          tf_buffer_.lookupTransform(head_frame_, point->header.frame_id, ros::Time(0), ros::Duration(0.2)));
      std::lock_guard<std::mutex> lock(mutex_);
      focus_in_head_ = head_from_frame * p;
      config_.focus_on_line_of_sight = false;
      NODELET_INFO("compositor: focus point set to (%.3f, %.3f, %.3f) m in %s", focus_in_head_->x(),
                   focus_in_head_->y(), focus_in_head_->z(), head_frame_.c_str());
    } catch (const tf2::TransformException& e) {
      NODELET_WARN("compositor: clicked point in '%s' not used: %s", point->header.frame_id.c_str(), e.what());
      return;
    }
    reconfigure_->updateConfig(config_);
  }

  void onBackground(const sensor_msgs::ImageConstPtr& msg) {
    try {
      cv::Mat bg = marvis_msgs::imageFromMsg(msg, enc::RGB8).clone();
      std::lock_guard<std::mutex> lock(mutex_);
      background_ = bg;
      NODELET_INFO("compositor: background %dx%d received", bg.cols, bg.rows);
    } catch (const std::invalid_argument& e) {
      NODELET_ERROR("compositor: background image (%s): %s", msg->encoding.c_str(), e.what());
    }
  }

  void onSubtraction(const sensor_msgs::ImageConstPtr& msg) { keep(subtraction_, msg, 4); }
  void onReference(const sensor_msgs::ImageConstPtr& msg) { keep(reference_, msg, kMaxWaiting); }
  void onLive(const sensor_msgs::ImageConstPtr& msg) { keep(live_, msg, kMaxWaiting); }
  void onVolumeDepth(const sensor_msgs::ImageConstPtr& msg) {
    keep(volume_depth_, msg, kMaxWaiting);
    arrived_.notify_one();
  }
  void onVolume(const sensor_msgs::ImageConstPtr& msg) {
    keep(volume_, msg, kMaxWaiting);
    arrived_.notify_one();
  }
  void onColour(const sensor_msgs::ImageConstPtr& image, const sensor_msgs::CameraInfoConstPtr& info) {
    diagnostics_->input();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      colour_.push_back({image, info});
      while (colour_.size() > kMaxWaiting) colour_.pop_front();
    }
    arrived_.notify_one();
  }

  void keep(std::deque<sensor_msgs::ImageConstPtr>& q, const sensor_msgs::ImageConstPtr& msg, std::size_t max) {
    std::lock_guard<std::mutex> lock(mutex_);
    q.push_back(msg);
    while (q.size() > max) q.pop_front();
  }

  static sensor_msgs::ImageConstPtr takeExact(std::deque<sensor_msgs::ImageConstPtr>& q, const ros::Time& t) {
    for (auto it = q.begin(); it != q.end(); ++it)
      if ((*it)->header.stamp == t) {
        sensor_msgs::ImageConstPtr m = *it;
        q.erase(q.begin(), it + 1);  // older ones will never be needed
        return m;
      }
    return nullptr;
  }

  static sensor_msgs::ImageConstPtr latestUpTo(const std::deque<sensor_msgs::ImageConstPtr>& q, const ros::Time& t,
                                               double max_gap) {
    sensor_msgs::ImageConstPtr best;
    for (const auto& m : q)
      if (m->header.stamp <= t && (t - m->header.stamp).toSec() <= max_gap &&
          (!best || m->header.stamp > best->header.stamp))
        best = m;
    return best;
  }
  static sensor_msgs::ImageConstPtr earliestAfter(const std::deque<sensor_msgs::ImageConstPtr>& q, const ros::Time& t,
                                                  double max_gap) {
    sensor_msgs::ImageConstPtr best;
    for (const auto& m : q)
      if (m->header.stamp > t && (m->header.stamp - t).toSec() <= max_gap &&
          (!best || m->header.stamp < best->header.stamp))
        best = m;
    return best;
  }

  static sensor_msgs::ImageConstPtr nearest(const std::deque<sensor_msgs::ImageConstPtr>& q, const ros::Time& t,
                                            double max_gap) {
    sensor_msgs::ImageConstPtr best;
    double best_gap = max_gap;
    for (const auto& m : q) {
      const double gap = std::abs((m->header.stamp - t).toSec());
      if (gap <= best_gap) best = m, best_gap = gap;
    }
    return best;
  }

  // Composes the newest colour image whose volume image and volume depth have arrived (every
  // one while it keeps up with the camera); on its own thread, so that no subscriber callback
  // waits (and drops images).
  void composeLoop() {
    while (true) {
      Colour colour;
      Partners with;
      CompositingParams params;
      cv::Mat background;
      std::optional<Eigen::Vector3d> focus_in_head;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        auto ready = [&](const Colour& c) {
          const ros::Time t = c.image->header.stamp;
          auto same = [&](const sensor_msgs::ImageConstPtr& m) { return m->header.stamp == t; };
          return std::any_of(volume_.begin(), volume_.end(), same) &&
                 std::any_of(volume_depth_.begin(), volume_depth_.end(), same);
        };
        auto it = colour_.end();
        arrived_.wait(lock, [&] {  // the newest ready one: older ones would only add latency
          for (it = colour_.end(); it != colour_.begin();)
            if (ready(*--it)) return true;
          it = colour_.end();
          return stopping_;
        });
        if (stopping_) return;
        colour = *it;
        const long superseded = std::count_if(colour_.begin(), it, ready);
        colour_.erase(colour_.begin(), it + 1);
        diagnostics_->superseded(std::size_t(superseded), "compositing");
        const ros::Time t = colour.image->header.stamp;
        with.volume = takeExact(volume_, t);
        with.volume_depth = takeExact(volume_depth_, t);
        // The depth frames around the colour image's instant, when both are here: a moving
        // occluder is placed between them. Else the live depth nearest that instant.
        const auto before = latestUpTo(live_, t, 2 * max_stamp_gap_),
                   after = earliestAfter(live_, t, 2 * max_stamp_gap_);
        with.live = before && after ? before : nearest(live_, t, max_stamp_gap_);
        if (before && after) with.live_after = after;
        // Each with the model's depth of its frame, or of one a frame or two before when the
        // tracker skipped it (the head moves little).
        if (with.live) with.reference = nearest(reference_, with.live->header.stamp, max_reference_age_);
        if (with.live_after)
          with.reference_after = nearest(reference_, with.live_after->header.stamp, max_reference_age_);
        with.subtraction = nearest(subtraction_, with.live ? with.live->header.stamp : t, max_reference_age_);
        params = params_;
        if (cycle_every_ > 0) params.technique = kCycle[std::size_t(frames_ / cycle_every_) % kCycle.size()];
        background = background_;
        focus_in_head = focus_in_head_;
      }
      compose(colour, with, background, params, focus_in_head);
    }
  }

  void compose(const Colour& colour, const Partners& with, const cv::Mat& background, CompositingParams params,
               const std::optional<Eigen::Vector3d>& focus_in_head) {
    const sensor_msgs::ImageConstPtr &volume = with.volume, &volume_depth = with.volume_depth, &live = with.live,
                                     &reference = with.reference, &live_after = with.live_after,
                                     &reference_after = with.reference_after, &subtraction = with.subtraction;
    const auto t0 = std::chrono::steady_clock::now();
    const ros::Time started = ros::Time::now();
    const std_msgs::Header& header = colour.image->header;
    CompositingFrame frame;
    try {
      frame.colour = marvis_msgs::imageFromMsg(colour.image, enc::RGB8);
      if (volume->width > 0 && volume->height > 0) {  // 0x0: the renderer had no volume for this image
        frame.volume = marvis_msgs::imageFromMsg(volume, enc::RGBA8);
        if (volume_depth->width > 0) frame.volume_depth = marvis_msgs::imageFromMsg(volume_depth, enc::TYPE_32FC1);
      }
      if (live) {
        frame.live_depth = marvis_msgs::imageFromMsg(live);
        if (reference)
          frame.reference_depth = marvis_msgs::depthFromMsg(*reference);  // NaN (REP 118) -> 0
        else
          NODELET_WARN_THROTTLE(5.0,
                                "compositor: no model depth (marvis/reference/depth) within %.0f ms of the colour "
                                "image: occluders judged against the drawn volume's depth",
                                max_reference_age_ * 1000);
        if (live_after) {
          frame.live_depth_after = marvis_msgs::imageFromMsg(live_after);
          if (reference_after) frame.reference_depth_after = marvis_msgs::depthFromMsg(*reference_after);
          const double span = (live_after->header.stamp - live->header.stamp).toSec();
          frame.live_weight = span > 0 ? (header.stamp - live->header.stamp).toSec() / span : 0.0;
        }
      } else {
        NODELET_WARN_THROTTLE(5.0,
                              "compositor: no live depth within %.0f ms of the colour image: no occlusion this frame",
                              max_stamp_gap_ * 1000);
      }
      if (subtraction) frame.subtraction = marvis_msgs::imageFromMsg(subtraction, enc::MONO8);
    } catch (const std::exception& e) {  // cv_bridge's, and depthFromMsg's std::invalid_argument
      return diagnostics_->dropFrame(e.what());
    }
    frame.background = background;
    const PinholeCamera camera = marvis_msgs::rectifiedCamera(*colour.info);
    if (focus_in_head) {
      try {
        const Eigen::Isometry3d camera_from_head =
            tf2::transformToEigen(tf_buffer_.lookupTransform(header.frame_id, head_frame_, header.stamp));
        params.cam.focus = camera_from_head * *focus_in_head;
      } catch (const tf2::TransformException& e) {
        NODELET_WARN_THROTTLE(5.0, "compositor: clicked focus not placed (%s): line of sight", e.what());
      }
    }
    try {
      compositor_.compose(frame, camera, params, result_);
    } catch (const std::invalid_argument& e) {
      NODELET_WARN_THROTTLE(5.0, "compositor: %s; published as the plain blend", e.what());
      params.technique = Technique::Blend;
      try {
        compositor_.compose(frame, camera, params, result_);
      } catch (const std::invalid_argument& e2) {
        return diagnostics_->dropFrame(e2.what());
      }
    }
    if (cycle_every_ > 0) {  // top right: the demo's exporter writes its own lines on the left
      int baseline = 0;
      const cv::Size text =
          cv::getTextSize(techniqueName(params.technique), cv::FONT_HERSHEY_SIMPLEX, 0.8, 2, &baseline);
      cv::putText(result_.image, techniqueName(params.technique), cv::Point(result_.image.cols - text.width - 12, 60),
                  cv::FONT_HERSHEY_SIMPLEX, 0.8, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
    }
    augmented_pub_.publish(cv_bridge::CvImage(header, enc::RGB8, result_.image).toImageMsg());
    diagnostics_->output(header.stamp);
    diagnostics_->setValue("technique", techniqueName(params.technique));
    if (occlusion_pub_.getNumSubscribers() > 0)
      occlusion_pub_.publish(cv_bridge::CvImage(header, enc::MONO8, result_.occlusion).toImageMsg());
    if (beta_pub_.getNumSubscribers() > 0) {
      cv::Mat beta8;
      result_.beta.convertTo(beta8, CV_8UC1, 255.0);
      beta_pub_.publish(cv_bridge::CvImage(header, enc::MONO8, beta8).toImageMsg());
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    timing_pub_.publish(marvis_msgs::stageTiming(header, "compositing", started, ms));
    if (!snapshot_dir_.empty() && snapshot_every_ > 0 && frames_ % snapshot_every_ == 0 && snapshot_techniques_ &&
        !frame.volume.empty())
      snapshotTechniques(frame, camera, params);
    if (!snapshot_dir_.empty() && snapshot_every_ > 0 && frames_ % snapshot_every_ == 0) {
      cv::Mat bgr;
      cv::cvtColor(result_.image, bgr, cv::COLOR_RGB2BGR);
      char name[96];
      std::snprintf(name, sizeof name, "/augmented_%s_%04d.png", techniqueName(params.technique), frames_);
      if (!cv::imwrite(snapshot_dir_ + name, bgr))
        NODELET_WARN_ONCE("compositor: cannot write %s", (snapshot_dir_ + name).c_str());
    }
    if (++frames_ % 300 == 0)
      NODELET_INFO("compositor: %d frames composited (%s), %.1f ms this frame", frames_,
                   techniqueName(params.technique), ms);
  }

  // The same frame composited with every technique, side by side with the camera image
  // (make demo's stills): snapshot_dir/techniques_NNNN.png.
  void snapshotTechniques(const CompositingFrame& frame, const PinholeCamera& camera, CompositingParams params) {
    std::vector<cv::Mat> tiles;
    auto label = [](cv::Mat tile, const std::string& text) {
      cv::putText(tile, text, cv::Point(12, 30), cv::FONT_HERSHEY_SIMPLEX, 0.8, cv::Scalar(0, 0, 0), 4, cv::LINE_AA);
      cv::putText(tile, text, cv::Point(12, 30), cv::FONT_HERSHEY_SIMPLEX, 0.8, cv::Scalar(255, 255, 255), 2,
                  cv::LINE_AA);
      return tile;
    };
    tiles.push_back(label(frame.colour.clone(), "camera"));
    Compositor compositor;
    CompositingResult r;
    cv::Mat cam_beta;
    for (Technique t : {Technique::Blend, Technique::Cam, Technique::SmoothContours, Technique::VisibleBackgroundCt,
                        Technique::VisibleBackgroundMri}) {
      params.technique = t;
      try {
        compositor.compose(frame, camera, params, r);
        tiles.push_back(label(r.image.clone(), techniqueName(t)));
        if (t == Technique::Cam) cam_beta = betaImage(r.beta);
      } catch (const std::invalid_argument& e) {
        // In its place CAM's weight of the real image (white: the camera, black: the volume).
        tiles.push_back(
            label(cam_beta.empty() ? cv::Mat(frame.colour.size(), CV_8UC3, cv::Scalar(40, 40, 40)) : cam_beta,
                  std::string(techniqueName(t)) + ": n/a; cam beta"));
        NODELET_INFO_ONCE("compositor: still without %s: %s", techniqueName(t), e.what());
      }
    }
    cv::Mat top, bottom, grid, bgr;
    cv::hconcat(std::vector<cv::Mat>(tiles.begin(), tiles.begin() + 3), top);
    cv::hconcat(std::vector<cv::Mat>(tiles.begin() + 3, tiles.end()), bottom);
    cv::vconcat(top, bottom, grid);
    cv::cvtColor(grid, bgr, cv::COLOR_RGB2BGR);
    char name[64];
    std::snprintf(name, sizeof name, "/techniques_%04d.png", frames_);
    if (!cv::imwrite(snapshot_dir_ + name, bgr))
      NODELET_WARN_ONCE("compositor: cannot write %s", (snapshot_dir_ + name).c_str());
  }

  static cv::Mat betaImage(const cv::Mat& beta) {
    cv::Mat grey, rgb;
    beta.convertTo(grey, CV_8UC1, 255.0);
    cv::cvtColor(grey, rgb, cv::COLOR_GRAY2RGB);
    return rgb;
  }

  static constexpr std::array<Technique, 4> kCycle{Technique::Blend, Technique::Cam, Technique::SmoothContours,
                                                   Technique::VisibleBackgroundCt};
  int cycle_every_ = 0;
  bool snapshot_techniques_ = false;
  std::string head_frame_, snapshot_dir_;
  double max_stamp_gap_ = 0.02, max_reference_age_ = 0.1;
  int snapshot_every_ = 30, frames_ = 0;
  std::mutex mutex_;  // queues, parameters, background, focus
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  boost::recursive_mutex config_mutex_;
  CompositorConfig config_;
  CompositingParams params_;
  std::optional<Eigen::Vector3d> focus_in_head_;
  cv::Mat background_;
  std::deque<Colour> colour_;
  std::deque<sensor_msgs::ImageConstPtr> volume_, volume_depth_, reference_, live_, subtraction_;
  std::condition_variable arrived_;
  bool stopping_ = false;
  std::thread worker_;
  Compositor compositor_;  // the worker's
  CompositingResult result_;
  tf2_ros::Buffer tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::Publisher augmented_pub_, occlusion_pub_, beta_pub_;
  image_transport::CameraSubscriber colour_sub_;
  image_transport::Subscriber volume_sub_, volume_depth_sub_, reference_sub_, live_sub_, background_sub_,
      subtraction_sub_;
  std::unique_ptr<marvis_msgs::LazyInputs> lazy_;  // uses the subscribers and publishers above
  ros::Subscriber clicked_sub_;
  ros::Publisher timing_pub_;
  std::unique_ptr<dynamic_reconfigure::Server<CompositorConfig>> reconfigure_;
};

}  // namespace marvis_render

PLUGINLIB_EXPORT_CLASS(marvis_render::CompositorNodelet, nodelet::Nodelet)

// KinfuTracker: the KinectFusion reference model and ICP tracking of the patient's head
// (the work lives in the ROS-free KinfuTracker).
//
// Subscribes marvis/segmentation/depth (32FC1 m or 16UC1 mm) with, paired by stamp,
// marvis/segmentation/depth_unfiltered (~use_unfiltered, default true) and the camera's whole
// depth_registered/image_rect (~judge_with_camera_depth, default true; the frame of the same
// stamp, when one came: a fit is then contradicted only where the camera saw beyond the
// model, not where the segmentation removed depth, KinfuParams::min_model_support), and
// marvis/segmentation/camera_info. Publishes tf ~parent_frame -> ~model_frame
// (camera_depth_optical_frame -> patient_head by default) and the same pose as
// marvis/tracking/head_pose (PoseStamped), marvis/tracking/status (with the reconstruction's
// progress), /diagnostics (rates, latency, drops, tracking state),
// marvis/reference/depth (the model's depth at the live pose, 32FC1, in the depth image's
// frame: registered depth is aligned with the colour camera), marvis/reference/cloud (the
// model surface in patient_head, throttled) and marvis/tracking/live_cloud (the live points
// coloured by their ICP residual, green 0 to red >= 5 mm), latched marvis/reference/model
// (the frozen model's mesh vertices with normals, in patient_head, for the registration; an
// empty cloud when the model is cleared) and marvis/timing (StageTiming "tracking"). The head's
// pose is published only for frames it was tracked in: a renderer then shows nothing rather
// than a stale placement. Services reset and finish_reconstruction (std_srvs/Trigger), save_model and load_model;
// with ~save_model_to the model is saved when reconstruction ends (for a restart). The model
// saved or loaded is named in ~session_model on the parameter server, which outlives the
// nodelet but not the master: a tracker respawned in the same session resumes from it.
#include <marvis_msgs/image_msg.h>
#include <marvis_msgs/camera_info.h>
#include <marvis_msgs/node_params.h>

#include "ros_params.h"
#include <marvis_msgs/depth_image.h>
#include <marvis_msgs/frame_memory.h>
#include <marvis_tracking/KinfuTrackerConfig.h>
#include <dynamic_reconfigure/server.h>
#include <marvis_msgs/stage_diagnostics.h>
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <image_transport/image_transport.h>
#include <image_transport/subscriber_filter.h>
#include <message_filters/sync_policies/exact_time.h>
#include <message_filters/synchronizer.h>
#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/RegionOfInterest.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/image_encodings.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>
#include <visualization_msgs/MarkerArray.h>

#include <marvis_msgs/LoadModel.h>
#include <std_srvs/Trigger.h>
#include <marvis_msgs/SaveModel.h>
#include <marvis_msgs/stage_timing.h>
#include <marvis_msgs/TrackingStatus.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <filesystem>
#include <functional>
#include <future>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <pluginlib/class_list_macros.hpp>

#include "marvis_tracking/kinfu_tracker.hpp"

namespace marvis_tracking {

namespace enc = sensor_msgs::image_encodings;

class KinfuTrackerNodelet : public nodelet::Nodelet {
  using SyncPolicy = message_filters::sync_policies::ExactTime<sensor_msgs::Image, sensor_msgs::Image>;

  void onInit() override {
    marvis_msgs::keepFreedMemoryForReuse();
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(nh, pnh, getName(), "tracking",
                                                                   marvis_msgs::StageDiagnosticsLimits::videoStage());
    marvis_msgs::NodeParams params(pnh);
    params.read("parent_frame", parent_frame_, std::string("camera_depth_optical_frame"));
    params.read("model_frame", model_frame_, std::string("patient_head"));
    params_ = readKinfuParams(params);
    clipped_params_ = readClippedCastParams(params);
    params.read("cloud_period", cloud_period_, 2.0);
    params.read("model_path", initial_model_, std::string());
    params.read("save_model_to", save_model_to_, std::string());
    params.read("use_unfiltered", use_unfiltered_, true);
    params.read("judge_with_camera_depth", judge_with_camera_depth_, true);
    params.notEmpty("parent_frame", parent_frame_);
    params.notEmpty("model_frame", model_frame_);
    params.require(parent_frame_ != model_frame_,
                   "~parent_frame and ~model_frame must differ (both are '" + parent_frame_ + "')");
    params.atLeast("cloud_period", cloud_period_, 0);
    if (!params.accept(getName(), diagnostics_.get())) return;
    resumeSessionModel();
    // Read while the subscriptions connect and the first frame comes (a respawn resumes sooner).
    if (!initial_model_.empty())
      preloaded_ = std::async(std::launch::async, [path = initial_model_] { return KinfuTracker::readModel(path); });

    it_ = std::make_unique<image_transport::ImageTransport>(nh);
    ref_depth_pub_ = it_->advertise("marvis/reference/depth", 2);
    clipped_mask_pub_ = it_->advertise("marvis/reference/clipped_mask", 2);
    clip_region_sub_ = nh.subscribe("marvis/render/clip_region", 1, &KinfuTrackerNodelet::onClipRegion, this);
    status_pub_ = nh.advertise<marvis_msgs::TrackingStatus>("marvis/tracking/status", 10);
    head_roi_pub_ = nh.advertise<sensor_msgs::RegionOfInterest>("marvis/tracking/head_roi", 2);
    head_pose_pub_ = nh.advertise<geometry_msgs::PoseStamped>("marvis/tracking/head_pose", 10);
    ref_cloud_pub_ = nh.advertise<sensor_msgs::PointCloud2>("marvis/reference/cloud", 1, true);
    live_cloud_pub_ = nh.advertise<sensor_msgs::PointCloud2>("marvis/tracking/live_cloud", 1);
    model_pub_ = nh.advertise<sensor_msgs::PointCloud2>("marvis/reference/model", 1, true);
    timing_pub_ = nh.advertise<marvis_msgs::StageTiming>("marvis/timing", 10);
    tf_buffer_ = std::make_unique<tf2_ros::Buffer>();
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_);
    info_sub_ = nh.subscribe("marvis/segmentation/camera_info", 2, &KinfuTrackerNodelet::onInfo, this);
    if (use_unfiltered_) {
      // Fuse the unfiltered depth, track with both (see KinfuTracker::process).
      filtered_sub_.subscribe(*it_, "marvis/segmentation/depth", 2);
      unfiltered_sub_.subscribe(*it_, "marvis/segmentation/depth_unfiltered", 2);
      sync_ =
          std::make_unique<message_filters::Synchronizer<SyncPolicy>>(SyncPolicy(5), filtered_sub_, unfiltered_sub_);
      sync_->registerCallback(&KinfuTrackerNodelet::onDepthPair, this);
    } else {
      depth_sub_ = it_->subscribe("marvis/segmentation/depth", 2, &KinfuTrackerNodelet::onDepth, this);
    }
    if (judge_with_camera_depth_)
      camera_depth_sub_ = it_->subscribe("depth_registered/image_rect", 10, &KinfuTrackerNodelet::onCameraDepth, this);
    // The parameters that may change while running (cfg/KinfuTracker.cfg; the values just read
    // are on the parameter server, so the first callback applies them again).
    reconfigure_ = std::make_unique<dynamic_reconfigure::Server<KinfuTrackerConfig>>(config_mutex_, pnh);
    reconfigure_->setCallback([this](KinfuTrackerConfig& c, uint32_t) { onReconfigure(c); });
    reset_srv_ = pnh.advertiseService("reset", &KinfuTrackerNodelet::onReset, this);
    finish_srv_ = pnh.advertiseService("finish_reconstruction", &KinfuTrackerNodelet::onFinish, this);
    save_srv_ = pnh.advertiseService("save_model", &KinfuTrackerNodelet::onSave, this);
    load_srv_ = pnh.advertiseService("load_model", &KinfuTrackerNodelet::onLoad, this);
    NODELET_INFO(
        "kinfu_tracker: TSDF %.0fx%.0fx%.0f cm at %d voxels across, truncation %.1f voxels; publishing %s -> %s",
        params_.tsdf.size_m.x() * 100, params_.tsdf.size_m.y() * 100, params_.tsdf.size_m.z() * 100,
        params_.tsdf.resolution, params_.tsdf.truncation_voxels, parent_frame_.c_str(), model_frame_.c_str());
  }

  // A tracker respawned after a crash finds the model this session saved or loaded and starts
  // from it (relocalising the head) instead of reconstructing with no user action.
  void resumeSessionModel() {
    std::string session;
    if (!initial_model_.empty() || !getPrivateNodeHandle().getParam("session_model", session) || session.empty())
      return;
    if (!std::filesystem::exists(session + ".tsdf")) {
      NODELET_WARN("kinfu_tracker: this session's model %s.tsdf is gone: reconstructing again", session.c_str());
      return;
    }
    initial_model_ = session;
    resumed_at_ = ros::WallTime::now();
    NODELET_WARN("kinfu_tracker: restarted: resuming from this session's model %s.tsdf", session.c_str());
  }

  void setSessionModel(const std::string& prefix) {
    if (prefix.empty())
      getPrivateNodeHandle().deleteParam("session_model");
    else
      getPrivateNodeHandle().setParam("session_model", prefix);
  }

  void onReconfigure(const KinfuTrackerConfig& c) {
    std::lock_guard<std::mutex> lock(mutex_);
    KinfuParams p = params_;
    p.icp.max_distance = float(c.icp_max_distance);
    p.icp.max_angle_deg = float(c.icp_max_angle_deg);
    p.z_max = float(c.z_max);
    p.auto_finish_yaw_span_deg = float(c.auto_finish_yaw_span_deg);
    p.auto_finish_min_frames = c.auto_finish_min_frames;
    p.auto_finish_after_frames = c.auto_finish_after_frames;
    p.recovery = c.recovery;
    try {
      if (tracker_)
        tracker_->setRuntimeParams(p);
      else
        KinfuTracker::checkRuntimeParams(p);  // checked before the first frame too
    } catch (const std::exception& e) {
      NODELET_ERROR("kinfu_tracker: %s; keeping the previous parameters", e.what());
      return;
    }
    params_ = p;
    cloud_period_ = c.cloud_period;
  }

  void onInfo(const sensor_msgs::CameraInfoConstPtr& info) {
    std::lock_guard<std::mutex> lock(mutex_);
    info_ = info;
  }

  // The tracker, created at the first frame from its camera_info (and again if it changes).
  bool ensureTracker(const sensor_msgs::CameraInfo& info, const sensor_msgs::Image& depth) {
    if (info.width != depth.width || info.height != depth.height) {
      diagnostics_->dropFrame("depth is " + std::to_string(depth.width) + "x" + std::to_string(depth.height) +
                              " but its camera_info says " + std::to_string(info.width) + "x" +
                              std::to_string(info.height));
      return false;
    }
    // Segmentation's camera_info is the rectified one (K = P).
    const PinholeCameraf K = marvis_msgs::rectifiedCamera(info).cast<float>();
    if (!K.valid()) {
      diagnostics_->dropFrame("camera_info has no focal length");
      return false;
    }
    if (tracker_) {
      if (tracker_->intrinsics() == K) return true;
      NODELET_WARN("kinfu_tracker: camera intrinsics changed: the model starts again");
    }
    tracker_ = std::make_unique<KinfuTracker>(params_, K);
    model_published_ = model_loaded_ = false;
    if (!initial_model_.empty()) {
      std::string message;
      if (preloaded_.valid())
        adoptModel(
            initial_model_, [this] { tracker_->adoptModel(preloaded_.get()); }, message);
      else
        loadModel(initial_model_, message);
      initial_model_.clear();
    }
    return true;
  }

  void onDepth(const sensor_msgs::ImageConstPtr& msg) { onDepthPair(msg, nullptr); }

  void onClipRegion(const visualization_msgs::MarkerArrayConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    clip_region_ = msg;
  }

  // The message's 16UC1 or 32FC1 pixels, checked (checkImageMsg) and shared, as cv_bridge's
  // toCvShare would give them; without cv_bridge, whose imgcodecs this library does not load.
  static cv::Mat sharedDepth(const sensor_msgs::Image& msg) {
    marvis_msgs::checkImageMsg(msg);
    if (msg.encoding != enc::TYPE_16UC1 && msg.encoding != enc::TYPE_32FC1)
      throw std::invalid_argument("depth encoding " + msg.encoding + " unsupported (32FC1 m or 16UC1 mm)");
    if (msg.is_bigendian) throw std::invalid_argument("big-endian depth images are unsupported");
    return cv::Mat(int(msg.height), int(msg.width), msg.encoding == enc::TYPE_16UC1 ? CV_16UC1 : CV_32FC1,
                   const_cast<uint8_t*>(msg.data.data()), msg.step);
  }

  // A CV_8UC1 image as a mono8 message (what cv_bridge's toImageMsg makes of it).
  static sensor_msgs::ImagePtr mono8Msg(const std_msgs::Header& header, const cv::Mat& image) {
    cv::Mat mask = image;
    if (mask.type() != CV_8UC1) image.convertTo(mask, CV_8U);
    auto msg = boost::make_shared<sensor_msgs::Image>();
    msg->header = header;
    msg->height = uint32_t(mask.rows);
    msg->width = uint32_t(mask.cols);
    msg->encoding = enc::MONO8;
    msg->is_bigendian = false;
    msg->step = uint32_t(mask.cols);
    msg->data.resize(std::size_t(mask.rows) * mask.cols);
    for (int v = 0; v < mask.rows; ++v) std::memcpy(&msg->data[std::size_t(v) * mask.cols], mask.ptr(v), mask.cols);
    return msg;
  }

  // Metres with 0 for none, cut beyond z_max unless `cut` is false (the camera's own depth: the
  // wall it saw counts there).
  cv::Mat toMetres(const sensor_msgs::ImageConstPtr& msg, bool cut = true) const {
    cv::Mat depth = msg->encoding == enc::TYPE_16UC1 ? depthToMetres(sharedDepth(*msg)) : sharedDepth(*msg).clone();
    if (cut)
      cutBeyond(depth, params_.z_max);  // also clears NaN
    else
      cv::patchNaNs(depth, 0.0);
    return depth;
  }

  // The camera's last frames: it comes before its segmentation, which finds its own here by stamp.
  void onCameraDepth(const sensor_msgs::ImageConstPtr& msg) {
    std::lock_guard<std::mutex> lock(camera_depth_mutex_);
    camera_depth_.push_back(msg);
    if (camera_depth_.size() > 15) camera_depth_.pop_front();  // half a second
  }

  sensor_msgs::ImageConstPtr cameraDepthAt(const ros::Time& stamp) {
    std::lock_guard<std::mutex> lock(camera_depth_mutex_);
    for (const auto& m : camera_depth_)
      if (m->header.stamp == stamp) return m;
    return nullptr;
  }

  void onDepthPair(const sensor_msgs::ImageConstPtr& msg, const sensor_msgs::ImageConstPtr& unfiltered) {
    const sensor_msgs::ImageConstPtr camera = judge_with_camera_depth_ ? cameraDepthAt(msg->header.stamp) : nullptr;
    if (judge_with_camera_depth_ && !camera) {
      ++frames_without_camera_depth_;
      NODELET_WARN_THROTTLE(10,
                            "kinfu_tracker: no camera depth on %s with the segmented depth's stamp: the fit is "
                            "judged on the segmented depth alone",
                            camera_depth_sub_.getTopic().c_str());
    }
    std::lock_guard<std::mutex> lock(mutex_);
    diagnostics_->input();
    if (!info_) return diagnostics_->dropFrame("no camera_info received on " + info_sub_.getTopic() + ": cannot track");
    for (const auto& m : {msg, unfiltered, camera})
      if (m && m->encoding != enc::TYPE_32FC1 && m->encoding != enc::TYPE_16UC1)
        return diagnostics_->dropFrame("depth encoding " + m->encoding + " unsupported (32FC1 m or 16UC1 mm)");
    if (unfiltered && (unfiltered->width != msg->width || unfiltered->height != msg->height))
      return diagnostics_->dropFrame("filtered and unfiltered depth differ in size");
    if (camera && (camera->width != msg->width || camera->height != msg->height))
      return diagnostics_->dropFrame("the camera's depth (" + std::to_string(camera->width) + "x" +
                                     std::to_string(camera->height) + ") and the segmented depth (" +
                                     std::to_string(msg->width) + "x" + std::to_string(msg->height) +
                                     ") differ in size");
    if (!ensureTracker(*info_, *msg)) return;
    cv::Mat depth, raw, whole;
    try {
      depth = toMetres(msg);
      if (unfiltered) raw = toMetres(unfiltered);
      if (camera && tracker_->frozen()) whole = toMetres(camera, false);  // only a frozen model's fit is judged
    } catch (const std::exception& e) {
      return diagnostics_->dropFrame(e.what());
    }
    const auto t0 = std::chrono::steady_clock::now();
    started_ = ros::Time::now();
    const TrackingState before = tracker_->state();
    const FrameReport report = tracker_->process(depth, raw, whole);
    const double total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (report.state != before || report.recovered || report.relocalized)
      NODELET_INFO("kinfu_tracker: %s -> %s%s%s%s", toString(before), toString(report.state),
                   report.recovered ? " (recovered by head-pose estimation)" : "",
                   report.relocalized ? " (relocalized)" : "",
                   report.message.empty() ? "" : (": " + report.message).c_str());
    else if (!report.tracked)
      NODELET_WARN_THROTTLE(2, "kinfu_tracker: frame not tracked: %s", report.message.c_str());
    if (++frames_ % 300 == 0)
      NODELET_INFO(
          "kinfu_tracker: %d frames, %s, %d integrated, ICP %.2f mm RMS, %.1f ms/frame%s", frames_,
          toString(report.state), tracker_->integratedFrames(), report.icp.rms * 1000, total_ms,
          frames_without_camera_depth_
              ? (", " + std::to_string(frames_without_camera_depth_.load()) + " without the camera's depth").c_str()
              : "");
    publishStatus(msg->header, report, total_ms);
    publishHeadRoi();
    if (report.tracked) {
      publishPose(msg->header);
      publishViews(msg->header);
    }
    if (tracker_->frozen() && !model_published_) onFrozen(msg->header.stamp);
    reportState(report, msg->header.stamp);
  }

  // Tracking state on /diagnostics: lost is a warning (the overlay is gone), the rest OK.
  void reportState(const FrameReport& report, const ros::Time& stamp) {
    using diagnostic_msgs::DiagnosticStatus;
    diagnostics_->output(stamp);
    const bool lost = report.state == TrackingState::Lost;
    // A restart stays visible for a while: the process died, whatever it resumed from.
    const bool restarted = !resumed_at_.isZero() && (ros::WallTime::now() - resumed_at_).toSec() < 10.0;
    diagnostics_->setState(lost || restarted ? DiagnosticStatus::WARN : DiagnosticStatus::OK,
                           std::string(toString(report.state)) +
                               (lost && !report.message.empty() ? ": " + report.message : "") +
                               (restarted ? " (restarted: resumed from this session's model)" : ""));
    diagnostics_->setValue("frames fused", std::to_string(tracker_->integratedFrames()));
    diagnostics_->setValue("yaw span (deg)", marvis_msgs::StageDiagnostics::fixed(tracker_->yawSpanDeg()));
    diagnostics_->setValue("ICP RMS (mm)", marvis_msgs::StageDiagnostics::fixed(report.icp.rms * 1000, 2));
    diagnostics_->setValue("model",
                           tracker_->frozen() ? (model_loaded_ ? "loaded" : "reconstructed") : "reconstructing");
  }

  // Reconstruction has just ended (or a model was loaded): the registration gets the model,
  // and a reconstructed one is saved for a restart.
  void onFrozen(const ros::Time& stamp) {
    model_published_ = true;
    model_pub_.publish(modelWithNormals(stamp));
    if (!save_model_to_.empty() && !model_loaded_) {
      try {
        const auto t0 = std::chrono::steady_clock::now();
        const std::filesystem::path folder = std::filesystem::path(save_model_to_).parent_path();
        if (!folder.empty()) std::filesystem::create_directories(folder);
        tracker_->saveModel(save_model_to_);
        setSessionModel(save_model_to_);
        NODELET_INFO("kinfu_tracker: model saved to %s.tsdf and .ply (%.2f s)", save_model_to_.c_str(),
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      } catch (const std::exception& e) {
        NODELET_ERROR("kinfu_tracker: cannot save the model to %s: %s", save_model_to_.c_str(), e.what());
      }
    }
  }

  // The frozen model's mesh vertices and normals in the model frame; empty without a model.
  sensor_msgs::PointCloud2 modelWithNormals(const ros::Time& stamp) const {
    sensor_msgs::PointCloud2 cloud;
    cloud.header.stamp = stamp;
    cloud.header.frame_id = model_frame_;
    sensor_msgs::PointCloud2Modifier mod(cloud);
    mod.setPointCloud2Fields(6, "x", 1, sensor_msgs::PointField::FLOAT32, "y", 1, sensor_msgs::PointField::FLOAT32, "z",
                             1, sensor_msgs::PointField::FLOAT32, "normal_x", 1, sensor_msgs::PointField::FLOAT32,
                             "normal_y", 1, sensor_msgs::PointField::FLOAT32, "normal_z", 1,
                             sensor_msgs::PointField::FLOAT32);
    // No tracker yet (a reset before the first frame) is no model either.
    const bool have =
        tracker_ && tracker_->frozen() && tracker_->mesh().normals.size() == tracker_->mesh().vertices.size();
    mod.resize(have ? tracker_->mesh().vertices.size() : 0);
    if (!have) return cloud;
    const TriangleMesh& mesh = tracker_->mesh();
    sensor_msgs::PointCloud2Iterator<float> p(cloud, "x"), n(cloud, "normal_x");
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i, ++p, ++n) {
      for (int a = 0; a < 3; ++a) p[a] = mesh.vertices[i][a], n[a] = mesh.normals[i][a];
    }
    return cloud;
  }

  // Where the tracked head lies (depth pixels; empty when not tracking): segmentation keeps
  // only the depth there for the next frame.
  void publishHeadRoi() {
    const cv::Rect r = tracker_->trackedHeadRoi();
    sensor_msgs::RegionOfInterest roi;
    roi.x_offset = uint32_t(r.x), roi.y_offset = uint32_t(r.y);
    roi.width = uint32_t(r.width), roi.height = uint32_t(r.height);
    head_roi_pub_.publish(roi);
  }

  void publishStatus(const std_msgs::Header& header, const FrameReport& r, double total_ms) {
    marvis_msgs::TrackingStatus s;
    s.header = header;
    s.state = r.recovered || r.relocalized               ? marvis_msgs::TrackingStatus::RECOVERED
              : r.state == TrackingState::Reconstructing ? marvis_msgs::TrackingStatus::RECONSTRUCTING
              : r.state == TrackingState::Tracking       ? marvis_msgs::TrackingStatus::TRACKING
                                                         : marvis_msgs::TrackingStatus::LOST;
    s.icp_residual = r.icp.rms;
    s.inlier_count = uint32_t(std::max(0, r.icp.inliers));
    s.icp_iterations = uint32_t(std::max(0, r.icp.iterations));
    s.frames_fused = uint32_t(std::max(0, tracker_->integratedFrames()));
    s.yaw_span_deg = tracker_->yawSpanDeg();
    s.preprocessing_ms = float(r.times.maps_ms);
    s.icp_ms = float(r.times.icp_ms);
    s.integration_ms = float(r.times.integrate_ms);
    s.raycast_ms = float(r.times.raycast_ms);
    s.recovery_ms = float(r.times.recovery_ms);
    s.total_ms = float(total_ms);
    status_pub_.publish(s);
    timing_pub_.publish(marvis_msgs::stageTiming(header, "tracking", started_, total_ms));
  }

  // patient_head in ~parent_frame: the tracker's pose is in the depth image's frame.
  void publishPose(const std_msgs::Header& header) {
    Eigen::Isometry3d parent_from_image = Eigen::Isometry3d::Identity();
    std::string parent = parent_frame_;
    if (parent_frame_ != header.frame_id) {
      try {
        parent_from_image =
            tf2::transformToEigen(tf_buffer_->lookupTransform(parent_frame_, header.frame_id, ros::Time(0)));
      } catch (const tf2::TransformException& e) {
        NODELET_WARN_THROTTLE(10, "kinfu_tracker: no tf %s -> %s (%s): publishing the head in %s instead",
                              parent_frame_.c_str(), header.frame_id.c_str(), e.what(), header.frame_id.c_str());
        parent = header.frame_id;
      }
    }
    geometry_msgs::TransformStamped t = tf2::eigenToTransform(parent_from_image * tracker_->pose().cast<double>());
    t.header.stamp = header.stamp;
    t.header.frame_id = parent;
    t.child_frame_id = model_frame_;
    tf_broadcaster_.sendTransform(t);
    // The same pose as a topic, for tools that record or plot poses rather than read tf.
    geometry_msgs::PoseStamped pose;
    pose.header = t.header;
    pose.pose.position.x = t.transform.translation.x, pose.pose.position.y = t.transform.translation.y;
    pose.pose.position.z = t.transform.translation.z;
    pose.pose.orientation = t.transform.rotation;
    head_pose_pub_.publish(pose);
  }

  void publishViews(const std_msgs::Header& header) {
    const ModelView& view = tracker_->modelView();
    if (ref_depth_pub_.getNumSubscribers() > 0)
      ref_depth_pub_.publish(marvis_msgs::depthToMsg(header, view.depth));  // REP 118: NaN for none
    if (clipped_mask_pub_.getNumSubscribers() > 0) publishClippedMask(header);
    if (live_cloud_pub_.getNumSubscribers() > 0 && !tracker_->liveFrame().vertices.empty())
      live_cloud_pub_.publish(liveCloud(header));
    const ros::WallTime now = ros::WallTime::now();
    if (ref_cloud_pub_.getNumSubscribers() > 0 && (now - last_cloud_).toSec() >= cloud_period_) {
      last_cloud_ = now;
      ref_cloud_pub_.publish(modelCloud(header.stamp));
    }
  }

  // The renderer's boxes (marvis/render/clip_region) in the model frame.
  bool clippedRegionInModel(ClippedRegion& region) {
    const visualization_msgs::Marker *volume = nullptr, *kept = nullptr;
    for (const auto& m : clip_region_->markers) {
      if (m.ns == "volume_box") volume = &m;
      if (m.ns == "kept_box") kept = &m;
    }
    if (!volume || !kept || volume->header.frame_id != kept->header.frame_id) {
      NODELET_ERROR_THROTTLE(10,
                             "kinfu_tracker: marvis/render/clip_region needs markers volume_box and kept_box in "
                             "one frame: no clipped mask");
      return false;
    }
    Eigen::Isometry3d model_from_volume;
    try {
      model_from_volume =
          tf2::transformToEigen(tf_buffer_->lookupTransform(model_frame_, volume->header.frame_id, ros::Time(0)));
    } catch (const tf2::TransformException& e) {
      NODELET_WARN_THROTTLE(10, "kinfu_tracker: the volume is not placed yet (%s): no clipped mask", e.what());
      return false;
    }
    auto inModel = [&](const visualization_msgs::Marker& m) {
      Eigen::Isometry3d pose;
      tf2::fromMsg(m.pose, pose);
      const Eigen::Isometry3d box = model_from_volume * pose;
      OrientedBox b;
      b.centre = box.translation().cast<float>();
      b.axes = box.linear().cast<float>();
      b.half = 0.5f * Eigen::Vector3f(float(m.scale.x), float(m.scale.y), float(m.scale.z));
      return b;
    };
    region.volume = inModel(*volume);
    region.kept = inModel(*kept);
    return true;
  }

  // Algorithm 4 at this frame's pose: VB-MRI's subtraction mask.
  void publishClippedMask(const std_msgs::Header& header) {
    if (!clip_region_) {
      NODELET_WARN_THROTTLE(10, "kinfu_tracker: nothing on marvis/render/clip_region yet: no clipped mask");
      return;
    }
    ClippedRegion region;
    if (!clippedRegionInModel(region)) return;
    const ros::Time started = ros::Time::now();
    const auto t0 = std::chrono::steady_clock::now();
    cv::Mat mask;
    try {
      mask = tracker_->volume().castClippedRegion(tracker_->intrinsics(), tracker_->pose(), region, clipped_params_,
                                                  tracker_->modelView().depth);
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(10, "kinfu_tracker: clipped mask: %s", e.what());
      return;
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    clipped_mask_pub_.publish(mono8Msg(header, mask));
    timing_pub_.publish(marvis_msgs::stageTiming(header, "clipped_model_cast", started, ms));
  }

  sensor_msgs::PointCloud2 liveCloud(const std_msgs::Header& header) const {
    const cv::Mat& live = tracker_->liveFrame().vertices[0];
    const cv::Mat residual = pointToPlaneResiduals(live, tracker_->modelView());
    sensor_msgs::PointCloud2 cloud;
    cloud.header = header;
    sensor_msgs::PointCloud2Modifier mod(cloud);
    mod.setPointCloud2FieldsByString(2, "xyz", "rgb");
    std::size_t n = 0;
    for (int v = 0; v < live.rows; v += 2)
      for (int u = 0; u < live.cols; u += 2) n += !std::isnan(live.at<cv::Vec3f>(v, u)[2]);
    mod.resize(n);
    sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
    sensor_msgs::PointCloud2Iterator<uint8_t> r(cloud, "r"), g(cloud, "g"), b(cloud, "b");
    for (int v = 0; v < live.rows; v += 2)
      for (int u = 0; u < live.cols; u += 2) {
        const cv::Vec3f p = live.at<cv::Vec3f>(v, u);
        if (std::isnan(p[2])) continue;
        const float e = residual.at<float>(v, u);
        const float a = std::isnan(e) ? 1.f : std::min(1.f, e / 0.005f);  // no model there: red
        *x = p[0], *y = p[1], *z = p[2];
        *r = uint8_t(255 * a), *g = uint8_t(255 * (1 - a)), *b = 40;
        ++x, ++y, ++z, ++r, ++g, ++b;
      }
    return cloud;
  }

  // The model surface in the model frame: its mesh once frozen, else the current view.
  sensor_msgs::PointCloud2 modelCloud(const ros::Time& stamp) const {
    std::vector<Eigen::Vector3f> points;
    if (!tracker_->mesh().vertices.empty()) {
      for (std::size_t i = 0; i < tracker_->mesh().vertices.size(); i += 3)
        points.push_back(tracker_->mesh().vertices[i]);
    } else {
      const cv::Mat& verts = tracker_->modelView().vertices;
      const Eigen::Isometry3f model_from_camera = tracker_->pose().inverse();
      for (int v = 0; v < verts.rows; v += 2)
        for (int u = 0; u < verts.cols; u += 2) {
          const cv::Vec3f p = verts.at<cv::Vec3f>(v, u);
          if (!std::isnan(p[2])) points.push_back(model_from_camera * Eigen::Vector3f(p[0], p[1], p[2]));
        }
    }
    sensor_msgs::PointCloud2 cloud;
    cloud.header.stamp = stamp;
    cloud.header.frame_id = model_frame_;
    sensor_msgs::PointCloud2Modifier mod(cloud);
    mod.setPointCloud2FieldsByString(1, "xyz");
    mod.resize(points.size());
    sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
    for (const auto& p : points) {
      *x = p.x(), *y = p.y(), *z = p.z();
      ++x, ++y, ++z;
    }
    return cloud;
  }

  bool onReset(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (tracker_) tracker_->reset();
    model_published_ = model_loaded_ = false;
    setSessionModel("");  // a reset is a new scan: a restart must not bring the old model back
    model_pub_.publish(modelWithNormals(ros::Time::now()));  // empty: the model is gone
    res.success = true;
    res.message = "model cleared: reconstructing again";
    NODELET_INFO("kinfu_tracker: %s", res.message.c_str());
    return true;
  }

  bool onFinish(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::string why = "no depth frame has arrived yet";
    res.success = tracker_ && tracker_->finishReconstruction(&why);
    res.message = res.success ? "reconstruction finished after " + std::to_string(tracker_->integratedFrames()) +
                                    " frames; mesh of " + std::to_string(tracker_->mesh().vertices.size()) + " vertices"
                              : why;
    if (res.success)
      NODELET_INFO("kinfu_tracker: %s", res.message.c_str());
    else
      NODELET_WARN("kinfu_tracker: finish_reconstruction refused: %s", res.message.c_str());
    return true;
  }

  bool onSave(marvis_msgs::SaveModel::Request& req, marvis_msgs::SaveModel::Response& res) {
    std::lock_guard<std::mutex> lock(mutex_);
    try {
      if (!tracker_) throw std::runtime_error("no model: no depth frame has arrived yet");
      if (req.path.empty()) throw std::runtime_error("empty path");
      tracker_->saveModel(req.path);
      res.files = {req.path + ".tsdf", req.path + ".ply"};
      res.success = true;
      res.message = "saved " + req.path + ".tsdf and .ply";
      NODELET_INFO("kinfu_tracker: %s", res.message.c_str());
    } catch (const std::exception& e) {
      res.success = false;
      res.message = e.what();
      NODELET_ERROR("kinfu_tracker: save_model failed: %s", e.what());
    }
    return true;
  }

  bool onLoad(marvis_msgs::LoadModel::Request& req, marvis_msgs::LoadModel::Response& res) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!tracker_) {
      initial_model_ = req.path;  // loaded when the first frame gives the intrinsics
      preloaded_ = {};            // not the one read at start
      res.success = true;
      res.message = "will load " + req.path + " at the first depth frame";
      return true;
    }
    res.success = loadModel(req.path, res.message);
    return true;
  }

  bool loadModel(const std::string& path, std::string& message) {
    return adoptModel(
        path, [&] { tracker_->loadModel(path); }, message);
  }

  // `load` puts the model saved at `path` into the tracker; the node then follows it.
  bool adoptModel(const std::string& path, const std::function<void()>& load, std::string& message) {
    try {
      load();
      setSessionModel(path);
      model_published_ = false;  // published with the next frame
      model_loaded_ = true;      // not saved again
      message = "loaded " + path + ".tsdf: " + std::to_string(tracker_->volume().allocatedBlocks()) +
                " blocks; relocalizing the head";
      NODELET_INFO("kinfu_tracker: %s", message.c_str());
      return true;
    } catch (const std::exception& e) {
      message = e.what();
      NODELET_ERROR("kinfu_tracker: load_model failed: %s", e.what());
      return false;
    }
  }

  KinfuParams params_;
  std::string parent_frame_, model_frame_, initial_model_, save_model_to_;
  bool model_published_ = false, model_loaded_ = false;
  ros::Time started_;         // when the current frame's work began
  ros::WallTime resumed_at_;  // when a restarted tracker took up this session's model
  double cloud_period_ = 2.0;
  std::unique_ptr<KinfuTracker> tracker_;
  std::future<KinfuTracker::SavedModel> preloaded_;  // the initial model, read at start
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::Subscriber depth_sub_;
  image_transport::SubscriberFilter filtered_sub_, unfiltered_sub_;
  std::unique_ptr<message_filters::Synchronizer<SyncPolicy>> sync_;
  image_transport::Subscriber camera_depth_sub_;
  std::mutex camera_depth_mutex_;
  std::deque<sensor_msgs::ImageConstPtr> camera_depth_;  // the last few, for their stamps
  bool use_unfiltered_ = true, judge_with_camera_depth_ = true;
  std::atomic<int> frames_without_camera_depth_{0};
  image_transport::Publisher ref_depth_pub_, clipped_mask_pub_;
  ros::Subscriber clip_region_sub_;
  visualization_msgs::MarkerArrayConstPtr clip_region_;
  ClippedCastParams clipped_params_;
  ros::Publisher head_roi_pub_, head_pose_pub_;
  ros::Publisher status_pub_, ref_cloud_pub_, live_cloud_pub_, model_pub_, timing_pub_;
  ros::Subscriber info_sub_;
  ros::ServiceServer reset_srv_, finish_srv_, save_srv_, load_srv_;
  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  std::mutex mutex_;
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  boost::recursive_mutex config_mutex_;
  std::unique_ptr<dynamic_reconfigure::Server<KinfuTrackerConfig>> reconfigure_;
  sensor_msgs::CameraInfoConstPtr info_;
  ros::WallTime last_cloud_;
  int frames_ = 0;
};

}  // namespace marvis_tracking

PLUGINLIB_EXPORT_CLASS(marvis_tracking::KinfuTrackerNodelet, nodelet::Nodelet)

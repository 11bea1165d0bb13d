// Rectify: removes the lens distortion of one camera stream, as image_proc's rectify does
// (Debian's ROS has no image_proc; ours shares the library's Rectifier with the benchmarks,
// so that they measure what the graph runs).
//
// Subscribes image and the camera_info beside it (the latest one serves: a driver need not
// stamp them alike); publishes image_rect, the same image seen by the pinhole camera of the
// camera_info's P.
// Depth (16UC1, 32FC1) takes the nearest raw pixel, colour is interpolated (~interpolation:
// auto, nearest or linear). A camera without distortion passes its images on uncopied.
// ~depth_pattern (a file of calibrate_depth_pattern; "" none): the depth sensor's fixed error
// per pixel, taken off each raw depth image before it is rectified (depth_pattern.hpp).
#include <limits>
#include <cv_bridge/cv_bridge.h>
#include <image_transport/camera_common.h>
#include <image_transport/image_transport.h>
#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <sensor_msgs/image_encodings.h>

#include <marvis_msgs/image_msg.h>
#include <marvis_msgs/depth_image.h>
#include <marvis_msgs/frame_memory.h>
#include <marvis_msgs/lazy_inputs.h>
#include <marvis_msgs/node_params.h>
#include <marvis_msgs/stage_diagnostics.h>

#include <memory>
#include <mutex>
#include <optional>
#include <pluginlib/class_list_macros.hpp>

#include "marvis_tracking/camera_calibration_msg.hpp"
#include "marvis_tracking/depth_pattern.hpp"

namespace marvis_tracking {

namespace enc = sensor_msgs::image_encodings;

class RectifyNodelet : public nodelet::Nodelet {
  void onInit() override {
    marvis_msgs::keepFreedMemoryForReuse();
    ros::NodeHandle& nh = getNodeHandle();
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(
        nh, getPrivateNodeHandle(), getName(), "rectification", marvis_msgs::StageDiagnosticsLimits::videoStage());
    marvis_msgs::NodeParams params(getPrivateNodeHandle());
    params.read("interpolation", interpolation_, std::string("auto"));
    params.oneOf("interpolation", interpolation_, {"auto", "nearest", "linear"});
    std::string pattern_path;
    params.read("depth_pattern", pattern_path, std::string());
    if (!params.accept(getName(), diagnostics_.get())) return;
    if (!pattern_path.empty()) {
      auto loaded = loadDepthPattern(pattern_path);
      if (loaded) {
        pattern_ = loaded.value();
        NODELET_INFO("rectify: depth pattern %s (%dx%d, %d walls, %.2f-%.2f m) taken off every depth image",
                     pattern_path.c_str(), pattern_.width, pattern_.height, pattern_.walls, pattern_.z_min_m,
                     pattern_.z_max_m);
      } else {
        NODELET_ERROR("rectify: %s; depth passes without its pattern removed", loaded.error().c_str());
      }
    }
    it_ = std::make_unique<image_transport::ImageTransport>(nh);
    image_topic_ = nh.resolveName("image");
    info_topic_ = image_transport::getCameraInfoTopic(image_topic_);
    lazy_ = std::make_unique<marvis_msgs::LazyInputs>(
        getName(), [this] { return pub_.getNumSubscribers() > 0; },
        [this] {
          // The first stage after the camera, and a cheap one: a queue that rides out a few
          // frames' scheduling stall on a loaded host, so that a frame missing downstream was
          // lost by the camera or the network (what face_segmentation reports), not here.
          sub_ = it_->subscribe("image", 5, &RectifyNodelet::onImage, this);
          info_sub_ = getNodeHandle().subscribe(info_topic_, 5, &RectifyNodelet::onInfo, this);
        },
        [this] {
          sub_.shutdown();
          info_sub_.shutdown();
        });
    {
      auto hold = lazy_->hold();
      pub_ = it_->advertise("image_rect", 2, lazy_->imageCallback(), lazy_->imageCallback());
    }
    lazy_->update();
    NODELET_INFO("rectify: %s (+ %s) -> %s, interpolation %s; inputs subscribed while image_rect has a subscriber",
                 image_topic_.c_str(), info_topic_.c_str(), pub_.getTopic().c_str(), interpolation_.c_str());
  }

  void onInfo(const sensor_msgs::CameraInfoConstPtr& info) {
    std::lock_guard<std::mutex> lock(mutex_);
    info_ = info;
  }

  // The rectifier of this camera_info: built once, again when the calibration changes.
  const Rectifier* rectifierFor(const sensor_msgs::CameraInfo& info) {
    const CameraCalibration c = calibrationOf(info);
    if (rectifier_ && rectifier_->camera() == c) return &*rectifier_;
    if (failed_ && *failed_ == c) return nullptr;
    auto r = Rectifier::create(c);
    if (!r.ok()) {
      NODELET_ERROR("rectify: camera_info on %s is unusable (%s): its images are dropped until it changes",
                    info_topic_.c_str(), r.error().c_str());
      failed_ = c;
      rectifier_.reset();
      return nullptr;
    }
    failed_.reset();
    rectifier_ = r.value();
    NODELET_INFO("rectify: %ux%u camera, %s", info.width, info.height,
                 rectifier_->identity() ? "no distortion: images pass unchanged"
                                        : ("distortion " + info.distortion_model + ": images remapped to P").c_str());
    return &*rectifier_;
  }

  void onImage(const sensor_msgs::ImageConstPtr& image) {
    diagnostics_->input();
    const std::string why = rectifyAndPublish(image);
    if (why.empty()) return diagnostics_->output(image->header.stamp);
    diagnostics_->dropFrame(why);
  }

  // Publishes the image rectified; returns why not ("" once published).
  std::string rectifyAndPublish(const sensor_msgs::ImageConstPtr& image) {
    sensor_msgs::CameraInfoConstPtr info;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      info = info_;
    }
    if (!info) return "no camera_info received on " + info_topic_ + ": cannot rectify " + image_topic_;
    if (image->width != info->width || image->height != info->height)
      return "image is " + std::to_string(image->width) + "x" + std::to_string(image->height) +
             " but its camera_info says " + std::to_string(info->width) + "x" + std::to_string(info->height);
    const Rectifier* rectifier = rectifierFor(*info);
    if (!rectifier) return "camera_info on " + info_topic_ + " is unusable";
    const bool depth =
        image->encoding == enc::TYPE_16UC1 || image->encoding == enc::TYPE_32FC1 || image->encoding == enc::MONO16;
    const bool remove_pattern = depth && !pattern_.empty();
    if (rectifier->identity() && !remove_pattern) {
      try {
        if (image->encoding == enc::TYPE_32FC1) reportNegativeDepth(marvis_msgs::imageFromMsg(image));
      } catch (const std::exception& e) {
        return "image of encoding '" + image->encoding + "': " + e.what();
      }
      pub_.publish(image);
      return "";
    }
    try {
      cv::Mat in = marvis_msgs::imageFromMsg(image);
      if (remove_pattern) in = withoutPattern(in);
      if (image->encoding == enc::TYPE_32FC1) reportNegativeDepth(in);
      const bool nearest = interpolation_ == "nearest" || (interpolation_ == "auto" && depth);
      cv_bridge::CvImage out(image->header, image->encoding);
      out.image = depth && nearest ? rectifier->rectifyDepth(in) : rectifier->rectifyColour(in, nearest);
      // REP 118: a float depth image has NaN where there is none (the map's border fills 0).
      if (image->encoding == enc::TYPE_32FC1)
        pub_.publish(marvis_msgs::depthToMsg(image->header, out.image));
      else
        pub_.publish(out.toImageMsg());
    } catch (const std::exception& e) {
      return "image of encoding '" + image->encoding + "': " + e.what();
    }
    return "";
  }

  // The raw depth without the sensor's fixed pattern; of another size than the pattern's, the
  // image passes as it is and the user hears why (nothing is dropped for it).
  cv::Mat withoutPattern(const cv::Mat& raw) {
    try {
      return removeDepthPattern(pattern_, raw);
    } catch (const std::invalid_argument& e) {
      diagnostics_->inputProblem(std::string(e.what()) + ": depth passes without its pattern removed");
      return raw;
    }
  }

  // Finite negative values are no depth under REP 118 (-Inf is "too close"): a camera's or a
  // driver's fault the user hears of.
  void reportNegativeDepth(const cv::Mat& depth) {
    if (cv::countNonZero((depth < 0) & (depth >= -std::numeric_limits<float>::max())) > 0)
      diagnostics_->inputProblem("depth holds negative values (no depth under REP 118): ignored");
  }

  std::string interpolation_;
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::Subscriber sub_;
  image_transport::Publisher pub_;
  ros::Subscriber info_sub_;
  std::string image_topic_, info_topic_;
  std::unique_ptr<marvis_msgs::LazyInputs> lazy_;  // uses the members above
  std::mutex mutex_;
  sensor_msgs::CameraInfoConstPtr info_;
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  std::optional<Rectifier> rectifier_;
  std::optional<CameraCalibration> failed_;
  DepthPattern pattern_;  // empty: none
};

}  // namespace marvis_tracking

PLUGINLIB_EXPORT_CLASS(marvis_tracking::RectifyNodelet, nodelet::Nodelet)

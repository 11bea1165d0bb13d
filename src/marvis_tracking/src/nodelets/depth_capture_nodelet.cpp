// DepthCapture: publishes an OpenNI2 RGB-D device (or .oni recording) as openni2_launch does,
// rgb/image_raw + camera_info and depth_registered/image_raw + camera_info (depth/ when the
// device cannot register), under the nodelet's namespace. The device work lives in the
// ROS-free library; this file only adapts parameters, topics and tf to it.
#include <marvis_msgs/node_params.h>

#include "ros_params.h"
#include <marvis_msgs/frame_memory.h>
#include <marvis_msgs/stage_diagnostics.h>
#include <camera_info_manager/camera_info_manager.h>
#include <cv_bridge/cv_bridge.h>
#include <geometry_msgs/TransformStamped.h>
#include <image_transport/image_transport.h>
#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_ros/static_transform_broadcaster.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <pluginlib/class_list_macros.hpp>
#include <thread>

#include "marvis_tracking/camera_tf_layout.hpp"
#include "marvis_tracking/capture_config.hpp"
#include "marvis_tracking/frame_pairer.hpp"
#include "marvis_tracking/openni2_device.hpp"

namespace marvis_tracking {
namespace {

sensor_msgs::CameraInfo toCameraInfo(const PinholeCamera& k, const std::string& frame_id) {
  sensor_msgs::CameraInfo info;
  info.header.frame_id = frame_id;
  info.width = k.width;
  info.height = k.height;
  info.distortion_model = "plumb_bob";
  const auto K = cameraMatrix(k);
  const auto P = projectionMatrix(k);
  info.D.assign(5, 0.0);  // none modelled: the driver reports a field of view only
  std::copy(K.begin(), K.end(), info.K.begin());
  std::copy(P.begin(), P.end(), info.P.begin());
  info.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  return info;
}

geometry_msgs::TransformStamped toTransformMsg(const StaticTransform& t, const ros::Time& stamp) {
  geometry_msgs::TransformStamped msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = t.parent;
  msg.child_frame_id = t.child;
  msg.transform.translation.x = t.translation[0];
  msg.transform.translation.y = t.translation[1];
  msg.transform.translation.z = t.translation[2];
  msg.transform.rotation.x = t.rotation_xyzw[0];
  msg.transform.rotation.y = t.rotation_xyzw[1];
  msg.transform.rotation.z = t.rotation_xyzw[2];
  msg.transform.rotation.w = t.rotation_xyzw[3];
  return msg;
}

}  // namespace

class DepthCaptureNodelet : public nodelet::Nodelet {
 public:
  ~DepthCaptureNodelet() override { stopCapture(); }

 private:
  void onInit() override;
  void advertise();
  void publishStaticTf();
  void stopCapture();

  void captureLoop();
  bool openDevice(OpenNI2Device& device, int attempt);
  void streamUntilFailure(OpenNI2Device& device, FramePairer& pairer);
  void handleFrame(const ReadResult& read, FramePairer& pairer);
  void publishPair(const FramePair& pair);
  sensor_msgs::CameraInfo cameraInfoFor(camera_info_manager::CameraInfoManager& manager,
                                        const PinholeCamera& fov_intrinsics, const std::string& frame_id,
                                        const char* what);
  void waitForRetry();

  CaptureConfig config_;
  std::string camera_;  // tf frame prefix, "camera" as in openni2_launch
  bool publish_tf_ = true;

  std::unique_ptr<image_transport::ImageTransport> image_transport_;
  image_transport::CameraPublisher rgb_pub_;
  image_transport::CameraPublisher depth_registered_pub_;
  image_transport::CameraPublisher depth_pub_;
  std::unique_ptr<camera_info_manager::CameraInfoManager> rgb_info_manager_;
  std::unique_ptr<camera_info_manager::CameraInfoManager> depth_info_manager_;
  std::unique_ptr<tf2_ros::StaticTransformBroadcaster> tf_broadcaster_;

  // Owned by the capture thread while a device is open.
  bool depth_registered_ = false;
  sensor_msgs::CameraInfo rgb_info_;
  sensor_msgs::CameraInfo depth_info_;

  std::thread capture_thread_;
  std::atomic<bool> running_{false};
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  std::mutex wake_mutex_;
  std::condition_variable wake_;
};

void DepthCaptureNodelet::onInit() {
  marvis_msgs::keepFreedMemoryForReuse();
  ros::NodeHandle& pnh = getPrivateNodeHandle();
  diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(getNodeHandle(), pnh, getName(), "capture",
                                                                 marvis_msgs::StageDiagnosticsLimits::videoStage());
  diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN, "opening the device");
  marvis_msgs::NodeParams params(pnh);
  params.read("camera", camera_, std::string("camera"));
  params.read("publish_tf", publish_tf_, true);
  config_ = readCaptureConfig(params, camera_);
  advertise();
  if (!params.accept(getName(), diagnostics_.get())) return;
  if (publish_tf_) publishStaticTf();
  running_ = true;
  capture_thread_ = std::thread(&DepthCaptureNodelet::captureLoop, this);
}

void DepthCaptureNodelet::advertise() {
  ros::NodeHandle& nh = getNodeHandle();
  image_transport_ = std::make_unique<image_transport::ImageTransport>(nh);
  rgb_pub_ = image_transport_->advertiseCamera("rgb/image_raw", 1);
  depth_registered_pub_ = image_transport_->advertiseCamera("depth_registered/image_raw", 1);
  depth_pub_ = image_transport_->advertiseCamera("depth/image_raw", 1);
  // The managers also offer rgb/set_camera_info and depth/set_camera_info for calibration.
  rgb_info_manager_ = std::make_unique<camera_info_manager::CameraInfoManager>(ros::NodeHandle(nh, "rgb"), "rgb_camera",
                                                                               config_.colour_camera_info_url);
  depth_info_manager_ = std::make_unique<camera_info_manager::CameraInfoManager>(
      ros::NodeHandle(nh, "depth"), "depth_camera", config_.depth_camera_info_url);
}

void DepthCaptureNodelet::publishStaticTf() {
  tf_broadcaster_ = std::make_unique<tf2_ros::StaticTransformBroadcaster>();
  std::vector<geometry_msgs::TransformStamped> transforms;
  const ros::Time now = ros::Time::now();
  for (const auto& t : cameraTfLayout(camera_)) transforms.push_back(toTransformMsg(t, now));
  tf_broadcaster_->sendTransform(transforms);
}

void DepthCaptureNodelet::stopCapture() {
  {
    std::lock_guard<std::mutex> lock(wake_mutex_);
    running_ = false;
  }
  wake_.notify_all();
  if (capture_thread_.joinable()) capture_thread_.join();
}

void DepthCaptureNodelet::captureLoop() {
  OpenNI2Device device;
  FramePairer pairer(static_cast<std::uint64_t>(config_.sync_tolerance_s * 1e6));
  for (int attempt = 1; running_; ++attempt) {
    if (!openDevice(device, attempt)) {
      waitForRetry();
      continue;
    }
    attempt = 0;
    pairer.reset();
    streamUntilFailure(device, pairer);
    device.close();
  }
}

bool DepthCaptureNodelet::openDevice(OpenNI2Device& device, int attempt) {
  auto opened = device.open(config_);
  if (!opened) {
    NODELET_ERROR_THROTTLE(config_.retry_period_s, "DepthCapture: %s (attempt %d, retrying every %.1f s)",
                           opened.error().c_str(), attempt, config_.retry_period_s);
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::ERROR,
                           "no device: " + opened.error() + " (attempt " + std::to_string(attempt) + ")");
    return false;
  }
  const OpenedDevice& d = opened.value();
  for (const auto& warning : d.warnings) NODELET_WARN("DepthCapture: %s", warning.c_str());
  depth_registered_ = d.depth_registered;
  rgb_info_ = cameraInfoFor(*rgb_info_manager_, d.colour_intrinsics, config_.colour_frame_id, "colour");
  // Registered depth lies in the colour camera, so it shares the colour camera's info.
  depth_info_ = depth_registered_
                    ? rgb_info_
                    : cameraInfoFor(*depth_info_manager_, d.depth_intrinsics, config_.depth_frame_id, "depth");
  diagnostics_->setHardwareId(d.device.uri + " (serial " + d.device.serial + ")");
  diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::OK, "streaming " + d.device.name);
  NODELET_INFO("DepthCapture: streaming '%s' (%s, serial '%s'): colour %dx%d@%d, depth %dx%d@%d, %s",
               d.device.uri.c_str(), d.device.name.c_str(), d.device.serial.c_str(), d.colour_mode.width,
               d.colour_mode.height, d.colour_mode.fps, d.depth_mode.width, d.depth_mode.height, d.depth_mode.fps,
               depth_registered_ ? "depth registered to colour" : "depth unregistered");
  return true;
}

void DepthCaptureNodelet::streamUntilFailure(OpenNI2Device& device, FramePairer& pairer) {
  constexpr int kReadTimeoutMs = 100;  // bounds how long stopping the nodelet waits
  while (running_) {
    const ReadResult read = device.readFrame(kReadTimeoutMs);
    if (read.status == ReadStatus::Failed) {
      NODELET_ERROR("DepthCapture: %s; waiting for the device again", read.error.c_str());
      diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::ERROR, "device lost: " + read.error);
      return;
    }
    if (read.status == ReadStatus::Frame) handleFrame(read, pairer);
  }
}

void DepthCaptureNodelet::handleFrame(const ReadResult& read, FramePairer& pairer) {
  diagnostics_->input();
  auto pair = read.kind == StreamKind::Depth ? pairer.addDepth(read.frame) : pairer.addColour(read.frame);
  if (pair) publishPair(*pair);
}

void DepthCaptureNodelet::publishPair(const FramePair& pair) {
  // Each image stamped with its own capture time, as openni2_camera does: the pair completes
  // now, with its later frame; the other was captured as much earlier as the device says.
  const ros::Time now = ros::Time::now();
  const CaptureAges ages = captureAges(pair);
  diagnostics_->output(ros::Time());  // stamped at capture: no latency of its own to report
  std_msgs::Header header;
  header.stamp = now - ros::Duration(ages.colour_s);
  header.frame_id = config_.colour_frame_id;
  if (rgb_pub_.getNumSubscribers() > 0) {
    auto info = boost::make_shared<sensor_msgs::CameraInfo>(rgb_info_);
    info->header = header;
    rgb_pub_.publish(cv_bridge::CvImage(header, sensor_msgs::image_encodings::RGB8, pair.colour.image).toImageMsg(),
                     info);
  }
  auto& depth_pub = depth_registered_ ? depth_registered_pub_ : depth_pub_;
  if (depth_pub.getNumSubscribers() == 0) return;
  header.stamp = now - ros::Duration(ages.depth_s);
  header.frame_id = depth_registered_ ? config_.colour_frame_id : config_.depth_frame_id;
  auto info = boost::make_shared<sensor_msgs::CameraInfo>(depth_info_);
  info->header = header;
  depth_pub.publish(cv_bridge::CvImage(header, sensor_msgs::image_encodings::TYPE_16UC1, pair.depth.image).toImageMsg(),
                    info);
}

// A calibration of another size than the stream would be wrong, so the FOV model is used then.
sensor_msgs::CameraInfo DepthCaptureNodelet::cameraInfoFor(camera_info_manager::CameraInfoManager& manager,
                                                           const PinholeCamera& fov_intrinsics,
                                                           const std::string& frame_id, const char* what) {
  if (!manager.isCalibrated()) return toCameraInfo(fov_intrinsics, frame_id);
  sensor_msgs::CameraInfo info = manager.getCameraInfo();
  if (static_cast<int>(info.width) != fov_intrinsics.width || static_cast<int>(info.height) != fov_intrinsics.height) {
    NODELET_WARN(
        "DepthCapture: the %s calibration is for %ux%u, the stream is %dx%d; "
        "using intrinsics from the field of view instead",
        what, info.width, info.height, fov_intrinsics.width, fov_intrinsics.height);
    return toCameraInfo(fov_intrinsics, frame_id);
  }
  info.header.frame_id = frame_id;
  return info;
}

void DepthCaptureNodelet::waitForRetry() {
  std::unique_lock<std::mutex> lock(wake_mutex_);
  wake_.wait_for(lock, std::chrono::duration<double>(config_.retry_period_s), [this] { return !running_; });
}

}  // namespace marvis_tracking

PLUGINLIB_EXPORT_CLASS(marvis_tracking::DepthCaptureNodelet, nodelet::Nodelet)

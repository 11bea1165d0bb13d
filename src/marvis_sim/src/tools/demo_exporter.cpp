// demo_exporter: subscribes to a replayed (or live) RGB-D stream and the augmented image and
// writes what a user wants to look at under an output folder: a video of the augmented image
// | depth | light probe, with the detected face, the tracker's and the registration's state,
// and the volume's axes as placed by the system (thick) beside the ground truth's (thin, when
// the recording has it: only this exporter reads it, no node of the graph does), and PNG
// snapshots. A ROS adapter only: detection comes from marvis_tracking's library.
#include <marvis_msgs/camera_info.h>
#include "marvis_tracking/face_detector.hpp"

#include <marvis_msgs/RegistrationStatus.h>
#include <marvis_msgs/SphericalHarmonics.h>
#include <marvis_msgs/TrackingStatus.h>

#include <cv_bridge/cv_bridge.h>
#include <message_filters/subscriber.h>
#include <message_filters/sync_policies/approximate_time.h>
#include <message_filters/synchronizer.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_ros/transform_listener.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <Eigen/Geometry>

#include <filesystem>
#include <memory>
#include <system_error>

namespace {

class DemoExporter {
 public:
  explicit DemoExporter(ros::NodeHandle& nh, ros::NodeHandle& pnh)
      : tf_listener_(tf_buffer_),
        rgb_(nh, "camera/rgb/image_raw", 30),
        depth_(nh, "camera/depth_registered/image_raw", 30),
        probe_(nh, "probe_camera/image_raw", 30),
        augmented_(nh, "marvis/augmented/image_raw", 30),
        sync_(Policy(60), rgb_, depth_, probe_, augmented_) {
    // Colour and depth of one frame carry their own capture times (a realistic recording: the
    // colour 12 ms after the depth); the augmented image has the colour's.
    sync_.setMaxIntervalDuration(ros::Duration(0.02));
    pnh.param<std::string>("out", out_, "build/demo");
    pnh.param<int>("snapshot_every", snapshot_every_, 60);
    if (snapshot_every_ < 1) {
      ROS_ERROR("demo_exporter: ~snapshot_every must be at least 1 (was %d): 60 used", snapshot_every_);
      snapshot_every_ = 60;
    }
    pnh.param<std::string>("volume_frame", volume_frame_, "medical_volume");
    pnh.param<std::string>("volume_frame_gt", volume_frame_gt_, "medical_volume_gt");
    pnh.param<std::string>("head_frame_gt", head_frame_gt_, "patient_head_gt");
    marvis_tracking::FaceDetectorParams fp;
    pnh.param<std::string>("cascade", fp.cascade_path, fp.cascade_path);
    detector_ = std::make_unique<marvis_tracking::FaceDetector>(fp);
    info_sub_ = nh.subscribe("camera/rgb/camera_info", 1, &DemoExporter::onInfo, this);
    sh_sub_ = nh.subscribe("marvis/lighting/sh", 1, &DemoExporter::onLighting, this);
    tracking_sub_ = nh.subscribe("marvis/tracking/status", 5, &DemoExporter::onTracking, this);
    registration_sub_ = nh.subscribe("marvis/registration/status", 1, &DemoExporter::onRegistration, this);
    sync_.registerCallback(&DemoExporter::onFrame, this);
    std::error_code error;
    std::filesystem::create_directories(out_, error);  // the other nodes write here too
    if (error) ROS_ERROR("demo_exporter: cannot create %s: %s", out_.c_str(), error.message().c_str());
    ROS_INFO("demo_exporter: writing to %s", out_.c_str());
  }

  ~DemoExporter() {
    if (video_.isOpened()) video_.release();
    if (frames_ > 0)
      ROS_INFO("demo_exporter: %d frames, face found in %d; wrote %s/recording.avi", frames_, faces_, out_.c_str());
  }

 private:
  void onInfo(const sensor_msgs::CameraInfoConstPtr& info) { K_ = info; }
  void onLighting(const marvis_msgs::SphericalHarmonicsConstPtr& sh) { sh_ = sh; }
  void onTracking(const marvis_msgs::TrackingStatusConstPtr& s) { tracking_ = s; }
  void onRegistration(const marvis_msgs::RegistrationStatusConstPtr& s) { registration_ = s; }

  // The tracker's and the registration's state as text.
  void drawState(cv::Mat& bgr) {
    static const char* states[] = {"reconstructing", "tracking", "lost", "recovered"};
    static const char* sources[] = {"none", "coarse", "automatic", "user", "saved"};
    std::string text = "tracker: ";
    text += tracking_ && tracking_->state < 4 ? states[tracking_->state] : "-";
    text += "   registration: ";
    if (registration_ && registration_->source < 5) {
      char r[96];
      std::snprintf(r, sizeof r, "%s, %.2f mm RMS", sources[registration_->source], registration_->rms_mm);
      text += r;
    } else {
      text += "-";
    }
    cv::putText(bgr, text, cv::Point(8, 42), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1);
  }

  // The lighting estimate as text: dominant direction (camera frame) and colour.
  void drawLighting(cv::Mat& bgr) {
    if (!sh_) return;
    char text[128];
    std::snprintf(text, sizeof(text), "light (SH) dir %+.2f %+.2f %+.2f%s", sh_->dominant_direction.x,
                  sh_->dominant_direction.y, sh_->dominant_direction.z, sh_->stale ? " (stale)" : "");
    cv::putText(bgr, text, cv::Point(8, bgr.rows - 12), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1);
  }

  void onFrame(const sensor_msgs::ImageConstPtr& rgb_msg, const sensor_msgs::ImageConstPtr& depth_msg,
               const sensor_msgs::ImageConstPtr& probe_msg, const sensor_msgs::ImageConstPtr& augmented_msg) {
    cv::Mat colour, rgb, depth, probe;
    try {
      colour = cv_bridge::toCvShare(rgb_msg, "bgr8")->image;
      rgb = cv_bridge::toCvCopy(augmented_msg, "bgr8")->image;
      depth = cv_bridge::toCvShare(depth_msg, "16UC1")->image;
      probe = cv_bridge::toCvCopy(probe_msg, "bgr8")->image;
    } catch (const cv_bridge::Exception& e) {
      ROS_ERROR_THROTTLE(5, "demo_exporter: cannot convert images: %s", e.what());
      return;
    }
    const auto face = detector_->detect(colour, true);
    if (face) {
      ++faces_;
      cv::rectangle(rgb, *face, cv::Scalar(0, 255, 0), 2);
      cv::putText(rgb, "face (Viola-Jones)", face->tl() + cv::Point(0, -6), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                  cv::Scalar(0, 255, 0), 1);
    }
    drawVolumeAxes(rgb, rgb_msg->header);
    drawLighting(rgb);
    drawState(rgb);
    cv::Mat depth_vis;
    depth.convertTo(depth_vis, CV_8U, 255.0 / 2500.0);  // 0 .. 2.5 m
    cv::applyColorMap(depth_vis, depth_vis, cv::COLORMAP_TURBO);
    depth_vis.setTo(cv::Scalar::all(0), depth == 0);
    cv::Mat probe_small;
    cv::resize(probe, probe_small, rgb.size() / 2);
    cv::Mat depth_small;
    cv::resize(depth_vis, depth_small, rgb.size() / 2, 0, 0, cv::INTER_NEAREST);
    cv::Mat right;
    cv::vconcat(depth_small, probe_small, right);
    cv::Mat mosaic;
    cv::hconcat(rgb, right, mosaic);
    char stamp[64];
    std::snprintf(stamp, sizeof(stamp), "t = %.2f s", (rgb_msg->header.stamp - first_stamp()).toSec());
    cv::putText(mosaic, stamp, cv::Point(8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(255, 255, 255), 1);

    if (!video_.isOpened()) {
      video_.open(out_ + "/recording.avi", cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, mosaic.size());
      if (!video_.isOpened()) ROS_ERROR("demo_exporter: cannot write %s/recording.avi", out_.c_str());
    }
    if (video_.isOpened()) video_.write(mosaic);
    if (frames_ % snapshot_every_ == 0) {
      char name[64];
      std::snprintf(name, sizeof(name), "/frame_%04d.png", frames_);
      cv::imwrite(out_ + name, mosaic);
    }
    if (frames_ == 0) {
      cv::imwrite(out_ + "/colour_first.png", colour);
      cv::imwrite(out_ + "/probe_first.png", probe);
    }
    ++frames_;
    ROS_INFO_THROTTLE(2.0, "demo_exporter: %d frames exported, face found in %d", frames_, faces_);
  }

  ros::Time first_stamp() {
    if (first_.isZero()) first_ = ros::Time::now();
    return first_;
  }

  bool lookup(const std::string& target, const std::string& frame, const ros::Time& stamp, Eigen::Isometry3d& out) {
    try {
      const auto t = tf_buffer_.lookupTransform(target, frame, stamp, ros::Duration(0.05));
      const auto& r = t.transform.rotation;
      const auto& p = t.transform.translation;
      out = Eigen::Isometry3d::Identity();
      out.linear() = Eigen::Quaterniond(r.w, r.x, r.y, r.z).toRotationMatrix();
      out.translation() = Eigen::Vector3d(p.x, p.y, p.z);
      return true;
    } catch (const tf2::TransformException&) {
      return false;
    }
  }

  // The volume's axes (5 cm) at its frame's origin as the system placed it (thick) and as the
  // ground truth has it (thin), and how far apart the two put the true head's centre.
  void drawVolumeAxes(cv::Mat& bgr, const std_msgs::Header& header) {
    if (!K_) return;
    const marvis::PinholeCamera k = marvis_msgs::rectifiedCamera(*K_);  // the augmented image is rectified
    auto project = [&](const Eigen::Vector3d& x) {
      return cv::Point(int(k.fx * x.x() / x.z() + k.cx), int(k.fy * x.y() / x.z() + k.cy));
    };
    const cv::Scalar colours[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 255, 0), cv::Scalar(255, 0, 0)};
    Eigen::Isometry3d est, gt, head_gt;
    const bool have_est = lookup(header.frame_id, volume_frame_, header.stamp, est);
    const bool have_gt = lookup(header.frame_id, volume_frame_gt_, header.stamp, gt);
    for (int pass = 0; pass < 2; ++pass) {
      if (!(pass == 0 ? have_gt : have_est)) continue;
      const Eigen::Isometry3d& t = pass == 0 ? gt : est;
      for (int a = 0; a < 3; ++a)
        cv::line(bgr, project(t.translation()), project(t * (0.05 * Eigen::Vector3d::Unit(a))), colours[a],
                 pass == 0 ? 1 : 3);
    }
    if (have_est && have_gt && lookup(header.frame_id, head_frame_gt_, header.stamp, head_gt)) {
      const Eigen::Vector3d c = head_gt.translation();
      const double mm = 1000 * (est * (gt.inverse() * c) - c).norm();
      char text[96];
      std::snprintf(text, sizeof text, "head centre placed %.1f mm from the truth", mm);
      cv::putText(bgr, text, cv::Point(8, 64), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1);
    }
  }

  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  message_filters::Subscriber<sensor_msgs::Image> rgb_, depth_, probe_, augmented_;
  using Policy = message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::Image,
                                                                 sensor_msgs::Image, sensor_msgs::Image>;
  message_filters::Synchronizer<Policy> sync_;
  ros::Subscriber info_sub_, sh_sub_, tracking_sub_, registration_sub_;
  marvis_msgs::TrackingStatusConstPtr tracking_;
  marvis_msgs::RegistrationStatusConstPtr registration_;
  marvis_msgs::SphericalHarmonicsConstPtr sh_;
  sensor_msgs::CameraInfoConstPtr K_;
  std::unique_ptr<marvis_tracking::FaceDetector> detector_;
  cv::VideoWriter video_;
  std::string out_, volume_frame_, volume_frame_gt_, head_frame_gt_;
  int snapshot_every_ = 60, frames_ = 0, faces_ = 0;
  ros::Time first_;
};

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "demo_exporter");
  ros::NodeHandle nh, pnh("~");
  try {
    DemoExporter exporter(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("demo_exporter: %s", e.what());
    return 1;
  }
  return 0;
}

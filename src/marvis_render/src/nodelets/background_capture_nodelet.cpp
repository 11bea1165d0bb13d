// BackgroundCapture: the room as the camera sees it before the patient sits down, for the
// visible-background techniques. Call marvis/background/capture (std_srvs/Trigger) with the
// scene empty: the next ~frames rectified colour images (camera/rgb/image_rect_color) are
// averaged, saved to ~file (PNG) and published, latched, on marvis/background/image. At start
// a saved ~file is loaded and published, so that a restart keeps it.
#include "marvis_render/compositing.hpp"

#include <cv_bridge/cv_bridge.h>
#include <marvis_msgs/image_msg.h>
#include <marvis_msgs/node_params.h>
#include <marvis_msgs/stage_diagnostics.h>
#include <image_transport/image_transport.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>
#include <sensor_msgs/image_encodings.h>
#include <std_srvs/Trigger.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <mutex>

namespace marvis_render {
namespace enc = sensor_msgs::image_encodings;

class BackgroundCaptureNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(nh, pnh, getName(), "background");
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::OK,
                           "no background of its own: call marvis/background/capture with the scene empty");
    marvis_msgs::NodeParams params(pnh);
    params.read("frames", frames_, 30);
    params.read("file", file_, std::string());
    params.read("frame_id", frame_id_, std::string("camera_rgb_optical_frame"));
    params.atLeast("frames", frames_, 1);
    if (!params.accept(getName(), diagnostics_.get())) return;
    it_ = std::make_unique<image_transport::ImageTransport>(nh);
    pub_ = nh.advertise<sensor_msgs::Image>("marvis/background/image", 1, true);
    service_ = nh.advertiseService("marvis/background/capture", &BackgroundCaptureNodelet::onCapture, this);
    if (!file_.empty()) loadSaved();
  }

  void loadSaved() {
    const cv::Mat bgr = cv::imread(file_, cv::IMREAD_COLOR);
    if (bgr.empty()) {
      NODELET_INFO(
          "background_capture: no saved background at %s yet; call marvis/background/capture with the "
          "scene empty",
          file_.c_str());
      return;
    }
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    std_msgs::Header h;
    h.stamp = ros::Time::now();
    h.frame_id = frame_id_;
    pub_.publish(cv_bridge::CvImage(h, enc::RGB8, rgb).toImageMsg());
    NODELET_INFO("background_capture: published the saved background %s (%dx%d)", file_.c_str(), rgb.cols, rgb.rows);
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::OK, "the saved background " + file_);
  }

  bool onCapture(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    std::lock_guard<std::mutex> lock(mutex_);
    averager_ = std::make_unique<BackgroundAverager>(frames_);
    sub_ = it_->subscribe("camera/rgb/image_rect_color", 2, &BackgroundCaptureNodelet::onImage, this);
    res.success = true;
    res.message = "capturing " + std::to_string(frames_) +
                  " frames of camera/rgb/image_rect_color; keep the scene "
                  "empty; marvis/background/image follows";
    NODELET_INFO("background_capture: %s", res.message.c_str());
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::OK, res.message);
    return true;
  }

  void onImage(const sensor_msgs::ImageConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!averager_) return;
    diagnostics_->input();
    try {
      averager_->add(marvis_msgs::imageFromMsg(msg, enc::RGB8));
    } catch (const std::exception& e) {  // a wrong encoding or a size change: start again
      NODELET_ERROR("background_capture: %s; capture abandoned, call the service again", e.what());
      diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN,
                             std::string("capture abandoned: ") + e.what() + "; call the service again");
      averager_.reset();
      sub_.shutdown();
      return;
    }
    if (!averager_->done()) return;
    const cv::Mat mean = averager_->mean();
    averager_.reset();
    sub_.shutdown();
    std_msgs::Header h = msg->header;
    pub_.publish(cv_bridge::CvImage(h, enc::RGB8, mean).toImageMsg());
    diagnostics_->output(ros::Time());
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::OK,
                           "background of " + std::to_string(frames_) + " frames");
    if (!file_.empty()) {
      std::error_code ignored;  // imwrite says if the folder still is not there
      std::filesystem::create_directories(std::filesystem::path(file_).parent_path(), ignored);
      cv::Mat bgr;
      cv::cvtColor(mean, bgr, cv::COLOR_RGB2BGR);
      if (cv::imwrite(file_, bgr)) {
        NODELET_INFO("background_capture: background of %d frames published and saved to %s", frames_, file_.c_str());
      } else {
        NODELET_ERROR("background_capture: background published but not saved: cannot write %s", file_.c_str());
        diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN,
                               "background published but not saved: cannot write " + file_);
      }
    } else {
      NODELET_INFO("background_capture: background of %d frames published (no ~file: not saved)", frames_);
    }
  }

  int frames_ = 30;
  std::string file_, frame_id_;
  std::mutex mutex_;
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  std::unique_ptr<BackgroundAverager> averager_;
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::Subscriber sub_;
  ros::Publisher pub_;
  ros::ServiceServer service_;
};

}  // namespace marvis_render

PLUGINLIB_EXPORT_CLASS(marvis_render::BackgroundCaptureNodelet, nodelet::Nodelet)

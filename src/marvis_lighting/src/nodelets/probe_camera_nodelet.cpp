// ProbeCamera: a plain webcam driver for the light probe (Debian has no ROS one), over
// OpenCV's VideoCapture (video_source.hpp): publishes probe_camera/image_raw (rgb8) and
// probe_camera/camera_info (camera_info_manager: ~camera_info_url, else a pinhole guess from
// the image size) at the camera's rate, in ~frame_id. A device that cannot be opened, or that
// stops delivering (unplugged), is logged and tried again every ~retry_period; a video file
// (for tests and demos) is played at ~fps and looped with ~loop. With ~parent_frame it also
// publishes where the webcam is, as static tf: ~parent_frame -> probe_camera_link (~pose: x y z
// yaw pitch roll, metres and radians, REP 103) -> ~frame_id (the optical frame).
// Exposure bracketing (~bracket_size > 1): the camera's manual exposure cycles through
// ~exposure / 2^(~bracket_stops k), k = 0 .. size - 1 (~bracket_settle_frames dropped after each
// change, while the camera applies it), every frame is still published on image_raw, and each
// complete cycle on probe_camera/bracket (marvis_msgs/ExposureBracket) for light_probe_sh's
// bracket mode. A video file is taken as recorded by such a cycling camera (frame k of each
// cycle at exposure k).
#include <marvis_msgs/frame_memory.h>
#include <marvis_msgs/node_params.h>
#include <marvis_msgs/stage_diagnostics.h>
#include "marvis_lighting/video_source.hpp"

#include <marvis_msgs/ExposureBracket.h>

#include <camera_info_manager/camera_info_manager.h>
#include <cv_bridge/cv_bridge.h>
#include <image_transport/image_transport.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2/LinearMath/Quaternion.h>
#include <tf2_ros/static_transform_broadcaster.h>

#include <atomic>
#include <cmath>
#include <sstream>
#include <memory>
#include <thread>

namespace marvis_lighting {

class ProbeCameraNodelet : public nodelet::Nodelet {
 public:
  ~ProbeCameraNodelet() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  void onInit() override {
    marvis_msgs::keepFreedMemoryForReuse();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(getNodeHandle(), pnh, getName(), "probe camera");
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN, "opening the camera");
    marvis_msgs::NodeParams params(pnh);
    params.read("device", config_.device, std::string("0"));
    params.read("width", config_.width, 640);
    params.read("height", config_.height, 480);
    params.read("fps", config_.fps, 30.0);
    params.read("exposure", config_.exposure, -1.0);
    params.read("frame_id", frame_id_, std::string("probe_camera_optical_frame"));
    params.read("retry_period", retry_period_, 3.0);
    params.read("loop", loop_, true);
    params.read("bracket_size", bracket_size_, 1);
    params.read("bracket_stops", bracket_stops_, 4.5);
    params.read("bracket_settle_frames", settle_frames_, 1);
    const std::string camera_name = params.get("camera_name", "probe_camera");
    const std::string url = params.get("camera_info_url", "");
    params.notEmpty("device", config_.device);
    params.atLeast("width", config_.width, 1);
    params.atLeast("height", config_.height, 1);
    params.positive("fps", config_.fps);
    params.positive("retry_period", retry_period_);
    params.atLeast("bracket_size", bracket_size_, 1);
    params.atLeast("bracket_settle_frames", settle_frames_, 0);
    if (bracket_size_ > 1) {
      params.require(config_.exposure > 0,
                     "bracketing (~bracket_size > 1) needs a manual ~exposure > 0, the bracket's longest");
      params.positive("bracket_stops", bracket_stops_);
    }
    readPlacement(params);
    if (!params.accept(getName(), diagnostics_.get())) return;
    ros::NodeHandle camera_nh(getNodeHandle(), "probe_camera");
    info_manager_ = std::make_unique<camera_info_manager::CameraInfoManager>(camera_nh, camera_name, url);
    it_ = std::make_unique<image_transport::ImageTransport>(camera_nh);
    publisher_ = it_->advertiseCamera("image_raw", 2);
    if (bracket_size_ > 1) {
      bracket_pub_ = camera_nh.advertise<marvis_msgs::ExposureBracket>("bracket", 2);
      NODELET_INFO("probe_camera: bracketing %d exposures %.1f stops apart from %g", bracket_size_, bracket_stops_,
                   config_.exposure);
    }
    publishPlacement();
    thread_ = std::thread([this] { run(); });
  }

  // ~parent_frame, ~link_frame and ~pose (x y z yaw pitch roll): where the probe camera sits.
  void readPlacement(marvis_msgs::NodeParams& params) {
    params.read("parent_frame", placement_parent_, std::string());
    params.read("link_frame", placement_link_, std::string("probe_camera_link"));
    const std::string pose = params.get("pose", "0 0 0 0 0 0");
    std::istringstream in(pose);
    for (double& x : placement_)
      if (!(in >> x)) {
        params.problem("~pose must be six numbers (x y z yaw pitch roll), not '" + pose + "'");
        break;
      }
  }

  void publishPlacement() {
    const std::string& parent = placement_parent_;
    const std::string& link = placement_link_;
    const double* v = placement_;
    if (parent.empty()) return;
    auto transform = [&](const std::string& from, const std::string& to, const double* p, double yaw, double pitch,
                         double roll) {
      geometry_msgs::TransformStamped t;
      t.header.stamp = ros::Time::now();
      t.header.frame_id = from;
      t.child_frame_id = to;
      t.transform.translation.x = p[0], t.transform.translation.y = p[1], t.transform.translation.z = p[2];
      tf2::Quaternion q;
      q.setRPY(roll, pitch, yaw);
      t.transform.rotation.x = q.x(), t.transform.rotation.y = q.y(), t.transform.rotation.z = q.z(),
      t.transform.rotation.w = q.w();
      return t;
    };
    const double zero[3] = {0, 0, 0};
    static_broadcaster_.sendTransform(
        {transform(parent, link, v, v[3], v[4], v[5]), transform(link, frame_id_, zero, -M_PI / 2, 0, -M_PI / 2)});
  }

  void run() {
    while (!stop_ && ros::ok()) {
      std::unique_ptr<VideoSource> source;
      try {
        source = std::make_unique<VideoSource>(config_);
        diagnostics_->setHardwareId(source->description());
        diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::OK, "streaming " + source->description());
        NODELET_INFO("probe_camera: %s, %dx%d at %.0f fps", source->description().c_str(), source->size().width,
                     source->size().height, source->fps());
      } catch (const std::exception& e) {
        if (failures_++ == 0)
          NODELET_ERROR("probe_camera: %s; trying again every %.1f s", e.what(), retry_period_);
        else
          NODELET_WARN_THROTTLE(5, "probe_camera: still %s (%d tries)", e.what(), failures_);
        diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::ERROR,
                               std::string("no camera: ") + e.what() + " (" + std::to_string(failures_) + " tries)");
        sleepFor(retry_period_);
        continue;
      }
      failures_ = 0;
      stream(*source);
    }
  }

  // Publishes frames until the source stops.
  void stream(VideoSource& source) {
    const double period = 1.0 / (source.isFile() ? config_.fps : std::max(1.0, source.fps()));
    ros::WallTime next = ros::WallTime::now();
    cv::Mat rgb;
    int frames = 0;
    bool bracketing = bracket_size_ > 1;
    marvis_msgs::ExposureBracket bracket;
    while (!stop_ && ros::ok()) {
      const int phase = bracketing ? frames % bracket_size_ : 0;
      const double exposure = config_.exposure * std::pow(2.0, -bracket_stops_ * phase);
      if (bracketing && !source.isFile()) {
        if (!source.setExposure(exposure)) {
          NODELET_ERROR("probe_camera: %s refuses manual exposure %g; publishing single frames",
                        source.description().c_str(), exposure);
          bracketing = false;
        }
        for (int k = 0; bracketing && k < settle_frames_; ++k) source.read(rgb);  // while the camera applies it
      }
      if (!source.read(rgb)) {
        if (source.isFile() && loop_ && frames > 0 && source.rewind()) {
          if (bracketing)
            frames = (frames + bracket_size_ - 1) / bracket_size_ * bracket_size_;  // a cycle starts again
          continue;
        }
        NODELET_WARN("probe_camera: %s stopped delivering frames after %d; reopening", source.description().c_str(),
                     frames);
        diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN,
                               source.description() + " stopped delivering frames");
        sleepFor(source.isFile() && !loop_ ? 1e9 : retry_period_);
        return;
      }
      ++frames;
      std_msgs::Header header;
      header.stamp = ros::Time::now();
      header.frame_id = frame_id_;
      sensor_msgs::CameraInfoPtr info(new sensor_msgs::CameraInfo(info_manager_->getCameraInfo()));
      if (info->width != unsigned(rgb.cols) || info->height != unsigned(rgb.rows) || info->K[0] == 0) {
        // No calibration (or one for another size): a pinhole with a 60 deg horizontal field of view.
        *info = sensor_msgs::CameraInfo();
        info->width = unsigned(rgb.cols);
        info->height = unsigned(rgb.rows);
        const double f = rgb.cols / (2 * std::tan(30 * M_PI / 180));
        info->K = {f, 0, (rgb.cols - 1) / 2.0, 0, f, (rgb.rows - 1) / 2.0, 0, 0, 1};
        info->P = {f, 0, (rgb.cols - 1) / 2.0, 0, 0, f, (rgb.rows - 1) / 2.0, 0, 0, 0, 1, 0};
        info->R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
        info->distortion_model = "plumb_bob";
        info->D.assign(5, 0.0);
      }
      info->header = header;
      const sensor_msgs::ImagePtr image =
          cv_bridge::CvImage(header, sensor_msgs::image_encodings::RGB8, rgb).toImageMsg();
      publisher_.publish(image, info);
      diagnostics_->output(ros::Time());
      if (bracketing) {
        if (phase == 0) bracket = marvis_msgs::ExposureBracket();
        bracket.images.push_back(*image);
        bracket.exposures.push_back(exposure);
        if (phase == bracket_size_ - 1) {
          bracket.header = header;
          bracket_pub_.publish(bracket);
        }
      }
      if (source.isFile()) {  // a file is paced; a camera paces itself
        next += ros::WallDuration(period);
        const ros::WallDuration wait = next - ros::WallTime::now();
        if (wait.toSec() > 0)
          wait.sleep();
        else
          next = ros::WallTime::now();
      }
    }
  }

  void sleepFor(double seconds) {
    const ros::WallTime until = ros::WallTime::now() + ros::WallDuration(std::min(seconds, 1e6));
    while (!stop_ && ros::ok() && ros::WallTime::now() < until) ros::WallDuration(0.05).sleep();
  }

  VideoSourceConfig config_;
  std::string frame_id_;
  std::string placement_parent_, placement_link_;  // empty parent: no placement published
  double placement_[6] = {};                       // x y z (m), yaw pitch roll (rad)
  double retry_period_ = 3.0;
  bool loop_ = true;
  int bracket_size_ = 1, settle_frames_ = 1;
  double bracket_stops_ = 4.5;
  ros::Publisher bracket_pub_;
  int failures_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::unique_ptr<camera_info_manager::CameraInfoManager> info_manager_;
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::CameraPublisher publisher_;
  tf2_ros::StaticTransformBroadcaster static_broadcaster_;
};

}  // namespace marvis_lighting

PLUGINLIB_EXPORT_CLASS(marvis_lighting::ProbeCameraNodelet, nodelet::Nodelet)

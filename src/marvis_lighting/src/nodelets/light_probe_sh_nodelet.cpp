// LightProbeSh: light-probe webcam image in, marvis/lighting/sh out (9 x RGB SH coefficients
// and the dominant light, expressed in `target_frame`), plus a debug image. All estimation
// lives in the ROS-free library (ProbeEstimator); this adapts topics, parameters and tf.
// With ~bracket it takes exposure brackets (probe_camera/bracket) instead, merged with the
// camera's response: ~response_curve's file, or, when that file does not exist yet, the
// response recovered from the first ~calibration_brackets brackets and saved there.
#include <marvis_msgs/frame_memory.h>
#include <marvis_msgs/node_params.h>

#include "ros_params.h"
#include "marvis_lighting/probe_estimator.hpp"
#include "sh_output.hpp"

#include <cv_bridge/cv_bridge.h>
#include <image_transport/image_transport.h>
#include <marvis_msgs/ExposureBracket.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_ros/transform_listener.h>

#include <Eigen/Geometry>

#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <thread>
#include <mutex>
#include <opencv2/imgproc.hpp>

namespace marvis_lighting {

class LightProbeShNodelet : public nodelet::Nodelet {
 public:
  ~LightProbeShNodelet() override {
    if (calibration_thread_.joinable()) calibration_thread_.join();
  }

 private:
  void onInit() override {
    marvis_msgs::keepFreedMemoryForReuse();
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    marvis_msgs::NodeParams params(pnh);
    ProbeEstimatorParams p = readProbeEstimatorParams(params);
    params.read("bracket", bracket_, false);
    params.read("calibration_brackets", calibration_brackets_, 3);
    if (bracket_ && !p.response_curve.empty() && !std::ifstream(p.response_curve)) {
      calibration_path_ = p.response_curve;  // recovered from the first brackets, then saved there
      p.response_curve.clear();
    }
    params.read("target_frame", target_frame_, std::string("camera_rgb_optical_frame"));
    params.read("debug_exposure", debug_exposure_, 1.0);
    // The room's light changes slowly: a live graph may estimate it less often than the
    // probe camera delivers, leaving the CPU to the stages each frame waits for.
    const double max_rate = params.get("max_rate", 0.0);
    params.atLeast("calibration_brackets", calibration_brackets_, 1);
    params.positive("debug_exposure", debug_exposure_);
    params.atLeast("max_rate", max_rate, 0);
    output_.advertise(nh, pnh, "light_probe_sh", getName(), max_rate);
    if (params.ok())
      params.check([&] { estimator_ = std::make_unique<ProbeEstimator>(p); });  // e.g. a bad response file
    if (!params.accept(getName(), output_.diagnostics())) return;
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(tf_buffer_);
    it_ = std::make_unique<image_transport::ImageTransport>(pnh);
    debug_pub_ = it_->advertise("debug_image", 1);
    if (bracket_) {
      bracket_sub_ = nh.subscribe("probe_camera/bracket", 2, &LightProbeShNodelet::onBracket, this);
      NODELET_INFO("light_probe_sh: exposure brackets from probe_camera/bracket, response %s",
                   !calibration_path_.empty()
                       ? ("recovered from the first brackets, saved to " + calibration_path_).c_str()
                   : !p.response_curve.empty() ? ("from " + p.response_curve).c_str()
                                               : "inverse gamma (give ~response_curve a path to recover and save it)");
    } else {
      image_transport::ImageTransport it(nh);
      image_sub_ = it.subscribe("probe_camera/image_raw", 2, &LightProbeShNodelet::onImage, this);
    }
    NODELET_INFO("light_probe_sh: w = %d, %s (%s), gamma %.2f, %s ball, smoothing %.2f, SH in '%s'", p.w,
                 p.mapping == ProbeMapping::kAngularMap ? "angular_map" : "mirror_ball",
                 p.camera ? "perspective, from fx/fy/cx/cy" : "orthographic", p.gamma,
                 p.fixed_ball ? "fixed" : "detected", p.smoothing,
                 target_frame_.empty() ? "the probe camera's frame" : target_frame_.c_str());
  }

  void onImage(const sensor_msgs::ImageConstPtr& msg) {
    if (!output_.due()) return;
    std::string why;
    const cv::Mat rgb = rgbOf(msg, why);
    if (rgb.empty()) return output_.fail(msg->header.stamp, why);
    const auto estimate = estimator_->update(rgb, why);
    if (!estimate) return output_.fail(msg->header.stamp, why);
    publish(*estimate, msg->header, rgb);
  }

  void onBracket(const marvis_msgs::ExposureBracketConstPtr& msg) {
    if (!output_.due()) return;
    std::vector<cv::Mat> frames;
    std::string why;
    for (const sensor_msgs::Image& image : msg->images) {
      frames.push_back(rgbOf(sensor_msgs::ImageConstPtr(msg, &image), why));  // shares the bracket's memory
      if (frames.back().empty()) return output_.fail(msg->header.stamp, "a bracket frame: " + why);
    }
    const std::vector<double> exposures(msg->exposures.begin(), msg->exposures.end());
    if (!calibration_path_.empty()) calibrate(frames, exposures);
    const auto estimate = estimator_->updateBracket(frames, exposures, why);
    if (!estimate) return output_.fail(msg->header.stamp, why);
    std_msgs::Header header = msg->header;
    if (header.frame_id.empty() && !msg->images.empty()) header.frame_id = msg->images.back().header.frame_id;
    publish(*estimate, header, frames[0]);
  }

  // Collects the first brackets and recovers the camera's response from them (the scene taken
  // as static meanwhile) on a thread of its own (seconds): estimates go on with inverse gamma
  // until it is ready, then use it; it is saved once.
  void calibrate(const std::vector<cv::Mat>& frames, const std::vector<double>& exposures) {
    {
      std::lock_guard<std::mutex> lock(response_mutex_);
      if (recovered_) {
        estimator_->setResponse(*recovered_);
        recovered_.reset();
        calibration_path_.clear();  // done
        return;
      }
    }
    if (calibrating_ || !checkBracket(frames, exposures).empty()) return;
    for (const cv::Mat& frame : frames) calibration_frames_.push_back(frame.clone());  // outlives the message
    calibration_exposures_.insert(calibration_exposures_.end(), exposures.begin(), exposures.end());
    if (int(calibration_frames_.size()) < calibration_brackets_ * int(frames.size())) return;
    calibrating_ = true;
    calibration_thread_ = std::thread([this, frames = std::move(calibration_frames_),
                                       times = std::move(calibration_exposures_), path = calibration_path_] {
      try {
        const ResponseCurve response = ResponseCurve::calibrate(frames, times);
        {
          std::lock_guard<std::mutex> lock(response_mutex_);
          recovered_ = response;
        }
        try {
          const std::filesystem::path parent = std::filesystem::path(path).parent_path();
          if (!parent.empty()) std::filesystem::create_directories(parent);
          response.save(path);
          NODELET_INFO("light_probe_sh: camera response recovered from %zu frames and saved to %s", frames.size(),
                       path.c_str());
        } catch (const std::exception& e) {
          NODELET_ERROR(
              "light_probe_sh: camera response recovered from %zu frames but not saved (%s): used in this "
              "run only",
              frames.size(), e.what());
        }
      } catch (const std::exception& e) {
        NODELET_ERROR("light_probe_sh: cannot recover the camera response: %s; merging with inverse gamma", e.what());
      }
    });
    calibration_frames_.clear();
    calibration_exposures_.clear();
  }

  // A good estimate, in the target frame.
  void publish(const ProbeEstimate& estimate, const std_msgs::Header& header, const cv::Mat& rgb) {
    ProbeEstimate e = estimate;
    std::string frame = header.frame_id;
    if (!target_frame_.empty() && target_frame_ != frame) {
      try {
        const auto t = tf_buffer_.lookupTransform(frame, target_frame_, header.stamp, ros::Duration(0.05));
        const auto& q = t.transform.rotation;
        const Eigen::Matrix3d R_probe_target = Eigen::Quaterniond(q.w, q.x, q.y, q.z).toRotationMatrix();
        e.sh = rotated(e.sh, R_probe_target);
        e.light = dominantLight(e.sh);
        frame = target_frame_;
      } catch (const tf2::TransformException& ex) {
        return output_.fail(header.stamp,
                            "no transform " + header.frame_id + " -> " + target_frame_ + ": " + ex.what());
      }
    }
    output_.publish(e.sh, e.light, header.stamp, frame);
    if (debug_pub_.getNumSubscribers() > 0) publishDebug(rgb, estimate, header);
  }

  // The input with the ball outlined and, beside it, a sphere lit by the estimate.
  void publishDebug(const cv::Mat& rgb, const ProbeEstimate& e, const std_msgs::Header& header) {
    cv::Mat out = rgb.clone();
    cv::circle(out, cv::Point2d(e.ball.x, e.ball.y), int(e.ball.radius), cv::Scalar(0, 255, 0), 2);
    const int size = std::min(160, std::min(out.rows, out.cols) / 2);
    renderShadedSphere(e, size, debug_exposure_).copyTo(out(cv::Rect(0, 0, size, size)));
    debug_pub_.publish(cv_bridge::CvImage(header, sensor_msgs::image_encodings::RGB8, out).toImageMsg());
  }

  std::unique_ptr<ProbeEstimator> estimator_;
  tf2_ros::Buffer tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::Subscriber image_sub_;
  ros::Subscriber bracket_sub_;
  std::thread calibration_thread_;
  bool calibrating_ = false;
  std::mutex response_mutex_;
  std::optional<ResponseCurve> recovered_;  // from the calibration thread, not yet in use
  bool bracket_ = false;
  int calibration_brackets_ = 3;
  std::string calibration_path_;  // where to save the response once recovered; empty: not recovering
  std::vector<cv::Mat> calibration_frames_;
  std::vector<double> calibration_exposures_;
  image_transport::Publisher debug_pub_;
  ShOutput output_;
  std::string target_frame_;
  double debug_exposure_ = 1.0;
};

}  // namespace marvis_lighting

PLUGINLIB_EXPORT_CLASS(marvis_lighting::LightProbeShNodelet, nodelet::Nodelet)

// FaceLighting: lighting from the patient's own face when there is no light probe. Pairs the
// tracker's marvis/reference/depth (the model's depth at the tracked pose, 32FC1 metres or
// 16UC1 mm, registered to colour) with the rectified colour image camera/rgb/image_rect_color
// nearest in time (at most ~max_pair_gap apart) and camera/rgb/camera_info (its P), and
// publishes marvis/lighting/sh (the 9 x RGB SH and the dominant light, in the depth image's
// frame) at most ~max_rate times a second. Parameters: ~gamma, ~albedo (skin reflectance
// prior, [r, g, b] linear), ~exposure (the colour camera's: 1 publishes in image units),
// ~stride. All estimation is in the ROS-free library (face_lighting.hpp). Bad input (a wrong
// encoding, sizes that differ, no colour image or camera_info yet, too few face pixels) is
// warned about and the last good estimate re-sent with stale = true.
#include <marvis_msgs/depth_image.h>
#include <marvis_msgs/frame_memory.h>
#include <marvis_msgs/node_params.h>

#include "ros_params.h"
#include "marvis_lighting/face_lighting.hpp"
#include "marvis_lighting/light_probe.hpp"
#include "sh_output.hpp"

#include <cv_bridge/cv_bridge.h>
#include <image_transport/image_transport.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/image_encodings.h>

#include <mutex>

namespace marvis_lighting {

class FaceLightingNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    marvis_msgs::keepFreedMemoryForReuse();
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    marvis_msgs::NodeParams params(pnh);
    params_ = readFaceLightingParams(params);
    const double max_rate = params.get("max_rate", 5.0);
    params.read("max_pair_gap", max_pair_gap_, 0.04);
    params.atLeast("max_rate", max_rate, 0);
    params.positive("max_pair_gap", max_pair_gap_);
    output_.advertise(nh, pnh, "face_lighting", getName(), max_rate);
    if (!params.accept(getName(), output_.diagnostics())) return;
    image_transport::ImageTransport it(nh);
    colour_sub_ = it.subscribe("camera/rgb/image_rect_color", 2, &FaceLightingNodelet::onColour, this);
    info_sub_ = nh.subscribe("camera/rgb/camera_info", 2, &FaceLightingNodelet::onInfo, this);
    reference_sub_ = it.subscribe("marvis/reference/depth", 2, &FaceLightingNodelet::onReference, this);
    NODELET_INFO(
        "face_lighting: SH from the face (reference depth + rectified colour), at most %.1f Hz, skin albedo "
        "%.2f %.2f %.2f, exposure %g, gamma %.2f",
        max_rate, params_.albedo.x(), params_.albedo.y(), params_.albedo.z(), params_.exposure, params_.gamma);
  }

  void onColour(const sensor_msgs::ImageConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    colours_[next_colour_ % 2] = msg;  // the two latest: one lies on each side of a depth stamp
    ++next_colour_;
  }

  void onInfo(const sensor_msgs::CameraInfoConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    info_ = msg;
  }

  void onReference(const sensor_msgs::ImageConstPtr& msg) {
    namespace enc = sensor_msgs::image_encodings;
    if (!output_.due()) return;
    sensor_msgs::ImageConstPtr colour;
    sensor_msgs::CameraInfoConstPtr info;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const auto& c : colours_)
        if (c && (!colour || std::abs((c->header.stamp - msg->header.stamp).toSec()) <
                                 std::abs((colour->header.stamp - msg->header.stamp).toSec())))
          colour = c;
      info = info_;
    }
    const ros::Time& stamp = msg->header.stamp;
    if (!info || info->P[0] <= 0)
      return output_.fail(stamp, "no camera/rgb/camera_info yet (its P gives the intrinsics)");
    if (!colour) return output_.fail(stamp, "no camera/rgb/image_rect_color yet");
    if (std::abs((colour->header.stamp - stamp).toSec()) > max_pair_gap_)
      return output_.fail(stamp,
                          "no colour image within " + std::to_string(max_pair_gap_) + " s of the reference depth");
    std::string why;
    const cv::Mat rgb = rgbOf(colour, why);
    if (rgb.empty()) return output_.fail(stamp, "the colour image: " + why);
    cv::Mat depth;
    try {
      depth = marvis_msgs::depthFromMsg(*msg);  // metres, 0 for none (REP 118's NaN too)
    } catch (const std::invalid_argument& e) {
      return output_.fail(stamp, std::string("reference depth: ") + e.what());
    }
    if (rgb.size() != depth.size())
      return output_.fail(stamp, "the colour image (" + std::to_string(rgb.cols) + "x" + std::to_string(rgb.rows) +
                                     ") and the reference depth (" + std::to_string(depth.cols) + "x" +
                                     std::to_string(depth.rows) + ") differ in size");
    const double fx = info->P[0], fy = info->P[5], cx = info->P[2], cy = info->P[6];
    const cv::Mat normals = normalsFromDepth(depth, fx, fy, cx, cy);
    const auto sh = estimateShFromFace(faceSamples(rgb, normals, cv::Mat(), fx, fy, cx, cy, params_), params_, why);
    if (!sh) return output_.fail(stamp, why);
    output_.publish(*sh, dominantLight(*sh), stamp, msg->header.frame_id);
  }

  FaceLightingParams params_;
  double max_pair_gap_ = 0.04;
  std::mutex mutex_;
  sensor_msgs::ImageConstPtr colours_[2];
  unsigned next_colour_ = 0;
  sensor_msgs::CameraInfoConstPtr info_;
  image_transport::Subscriber colour_sub_, reference_sub_;
  ros::Subscriber info_sub_;
  ShOutput output_;
};

}  // namespace marvis_lighting

PLUGINLIB_EXPORT_CLASS(marvis_lighting::FaceLightingNodelet, nodelet::Nodelet)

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
#include <marvis_msgs/frame_memory.h>
#include "marvis_lighting/face_lighting.hpp"
#include "marvis_lighting/light_probe.hpp"

#include <cv_bridge/cv_bridge.h>
#include <image_transport/image_transport.h>
#include <marvis_msgs/SphericalHarmonics.h>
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
    pnh.param("gamma", params_.gamma, params_.gamma);
    pnh.param("exposure", params_.exposure, params_.exposure);
    pnh.param("stride", params_.stride, params_.stride);
    pnh.param("max_rate", max_rate_, 5.0);
    pnh.param("max_pair_gap", max_pair_gap_, 0.04);
    std::vector<double> albedo;
    if (pnh.getParam("albedo", albedo)) {
      if (albedo.size() == 3 && albedo[0] > 0 && albedo[1] > 0 && albedo[2] > 0)
        params_.albedo = Eigen::Vector3d(albedo[0], albedo[1], albedo[2]);
      else
        NODELET_ERROR("face_lighting: ~albedo must be three positive numbers [r, g, b]; keeping %.2f %.2f %.2f",
                      params_.albedo.x(), params_.albedo.y(), params_.albedo.z());
    }
    sh_pub_ = nh.advertise<marvis_msgs::SphericalHarmonics>("marvis/lighting/sh", 5);
    image_transport::ImageTransport it(nh);
    colour_sub_ = it.subscribe("camera/rgb/image_rect_color", 2, &FaceLightingNodelet::onColour, this);
    info_sub_ = nh.subscribe("camera/rgb/camera_info", 2, &FaceLightingNodelet::onInfo, this);
    reference_sub_ = it.subscribe("marvis/reference/depth", 2, &FaceLightingNodelet::onReference, this);
    NODELET_INFO("face_lighting: SH from the face (reference depth + rectified colour), at most %.1f Hz, skin albedo "
                 "%.2f %.2f %.2f, exposure %g, gamma %.2f",
                 max_rate_, params_.albedo.x(), params_.albedo.y(), params_.albedo.z(), params_.exposure, params_.gamma);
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
    if (max_rate_ > 0) {
      const ros::WallTime now = ros::WallTime::now();
      if ((now - last_processed_).toSec() < 0.95 / max_rate_) return;
      last_processed_ = now;
    }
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
    if (!info || info->P[0] <= 0) return fail(msg->header, "no camera/rgb/camera_info yet (its P gives the intrinsics)");
    if (!colour) return fail(msg->header, "no camera/rgb/image_rect_color yet");
    if (std::abs((colour->header.stamp - msg->header.stamp).toSec()) > max_pair_gap_)
      return fail(msg->header, "no colour image within " + std::to_string(max_pair_gap_) + " s of the reference depth");
    cv::Mat depth, rgb;
    try {
      if (msg->encoding == enc::TYPE_32FC1) depth = cv_bridge::toCvShare(msg)->image;
      else if (msg->encoding == enc::TYPE_16UC1) cv_bridge::toCvShare(msg)->image.convertTo(depth, CV_32FC1, 0.001);
      else return fail(msg->header, "unsupported reference depth encoding '" + msg->encoding + "' (expected 32FC1 or 16UC1)");
      if (colour->encoding != enc::RGB8 && colour->encoding != enc::BGR8 && colour->encoding != enc::RGBA8 &&
          colour->encoding != enc::BGRA8)
        return fail(msg->header, "unsupported colour encoding '" + colour->encoding + "' (expected rgb8, bgr8, rgba8 or bgra8)");
      rgb = cv_bridge::toCvShare(colour, enc::RGB8)->image;
    } catch (const cv_bridge::Exception& e) {
      return fail(msg->header, std::string("cannot read the images: ") + e.what());
    }
    if (rgb.size() != depth.size())
      return fail(msg->header, "the colour image (" + std::to_string(rgb.cols) + "x" + std::to_string(rgb.rows) +
                                   ") and the reference depth (" + std::to_string(depth.cols) + "x" +
                                   std::to_string(depth.rows) + ") differ in size");
    const double fx = info->P[0], fy = info->P[5], cx = info->P[2], cy = info->P[6];
    const cv::Mat normals = normalsFromDepth(depth, fx, fy, cx, cy);
    std::string why;
    const auto sh = estimateShFromFace(faceSamples(rgb, normals, cv::Mat(), fx, fy, cx, cy, params_), params_, why);
    if (!sh) return fail(msg->header, why);
    const DominantLight light = dominantLight(*sh);
    auto m = boost::make_shared<marvis_msgs::SphericalHarmonics>();
    m->header = msg->header;
    for (int i = 0; i < kShCount; ++i) {
      m->red[i] = float(sh->rgb[i].x());
      m->green[i] = float(sh->rgb[i].y());
      m->blue[i] = float(sh->rgb[i].z());
    }
    m->dominant_direction.x = light.direction.x();
    m->dominant_direction.y = light.direction.y();
    m->dominant_direction.z = light.direction.z();
    m->dominant_color.r = float(light.colour.x());
    m->dominant_color.g = float(light.colour.y());
    m->dominant_color.b = float(light.colour.z());
    m->dominant_color.a = 1.0f;
    m->stale = false;
    last_ = m;
    sh_pub_.publish(m);
  }

  // Why nothing fresh: a new reason at once, the same one at most every 2 s; the last good
  // estimate re-sent, marked stale.
  void fail(const std_msgs::Header& header, const std::string& why) {
    const ros::WallTime now = ros::WallTime::now();
    if (why != last_warning_ || (now - last_warning_time_).toSec() >= 2.0) {
      NODELET_WARN("face_lighting: %s; keeping the last good estimate", why.c_str());
      last_warning_ = why;
      last_warning_time_ = now;
    }
    if (!last_) return;
    marvis_msgs::SphericalHarmonics stale = *last_;
    stale.header.stamp = header.stamp;
    stale.stale = true;
    sh_pub_.publish(stale);
  }

  FaceLightingParams params_;
  double max_rate_ = 5, max_pair_gap_ = 0.04;
  std::mutex mutex_;
  sensor_msgs::ImageConstPtr colours_[2];
  unsigned next_colour_ = 0;
  sensor_msgs::CameraInfoConstPtr info_;
  image_transport::Subscriber colour_sub_, reference_sub_;
  ros::Subscriber info_sub_;
  ros::Publisher sh_pub_;
  marvis_msgs::SphericalHarmonicsPtr last_;
  ros::WallTime last_processed_;
  std::string last_warning_;
  ros::WallTime last_warning_time_;
};

}  // namespace marvis_lighting

PLUGINLIB_EXPORT_CLASS(marvis_lighting::FaceLightingNodelet, nodelet::Nodelet)

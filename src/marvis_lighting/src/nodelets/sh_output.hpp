// What the lighting nodelets (LightProbeSh, FaceLighting) share: publishing marvis/lighting/sh
// at most ~max_rate times a second, and failing alike (the reason logged, a new one at once
// and the same one at most every 2 s; the last good estimate re-sent with stale = true), and
// reading a colour image as 8-bit RGB; and reporting on /diagnostics (stale lighting is a
// warning).
#pragma once

#include "marvis_lighting/light_probe.hpp"

#include <cv_bridge/cv_bridge.h>
#include "marvis_lighting/sh_conversions.h"
#include <marvis_msgs/image_msg.h>
#include <marvis_msgs/SphericalHarmonics.h>
#include <marvis_msgs/stage_diagnostics.h>
#include <ros/ros.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>

#include <memory>
#include <string>

namespace marvis_lighting {

class ShOutput {
 public:
  // `node` names the nodelet in its warnings, `node_name` (its getName()) on /diagnostics;
  // max_rate 0: every input.
  void advertise(ros::NodeHandle& nh, ros::NodeHandle& pnh, const std::string& node, const std::string& node_name,
                 double max_rate) {
    node_ = node;
    max_rate_ = max_rate;
    pub_ = nh.advertise<marvis_msgs::SphericalHarmonics>("marvis/lighting/sh", 5);
    marvis_msgs::StageDiagnosticsLimits limits;
    limits.stall_s = 5.0;  // the room's light changes slowly; ~max_rate may be 1 Hz
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(nh, pnh, node_name, "lighting", limits);
  }

  // Whether an input arriving now should be processed: not while nobody subscribes to the SH,
  // and (the room's light changes slowly) a live graph may estimate it less often than its
  // inputs arrive.
  bool due() {
    if (pub_.getNumSubscribers() == 0) return false;  // nobody takes the SH: no work
    diagnostics_->input();
    if (max_rate_ <= 0) return true;
    const ros::WallTime now = ros::WallTime::now();
    if ((now - last_processed_).toSec() < 0.95 / max_rate_) return false;
    last_processed_ = now;
    return true;
  }

  void publish(const ShCoefficients& sh, const DominantLight& light, const ros::Time& stamp, const std::string& frame) {
    std_msgs::Header header;
    header.stamp = stamp;
    header.frame_id = frame;
    auto m = boost::make_shared<marvis_msgs::SphericalHarmonics>(shToMsg(sh, light, header));
    last_ = m;
    pub_.publish(m);
    diagnostics_->output(stamp);
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::OK, "fresh estimates");
  }

  marvis_msgs::StageDiagnostics* diagnostics() { return diagnostics_.get(); }

  // No fresh estimate for the input stamped `stamp`, because of `why`.
  void fail(const ros::Time& stamp, const std::string& why) {
    if (diagnostics_->dropped(why, 2.0)) ROS_WARN("%s: %s; keeping the last good estimate", node_.c_str(), why.c_str());
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN, "stale lighting: " + why);
    if (!last_) return;
    marvis_msgs::SphericalHarmonics stale = *last_;
    stale.header.stamp = stamp;
    stale.stale = true;
    pub_.publish(stale);
  }

 private:
  std::string node_;
  double max_rate_ = 0;
  ros::Publisher pub_;
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  marvis_msgs::SphericalHarmonicsPtr last_;
  ros::WallTime last_processed_;
};

// A colour image (rgb8, bgr8, rgba8 or bgra8) as 8-bit RGB, shared with the message where it
// already is; empty, with `why`, for another encoding or an unreadable image.
inline cv::Mat rgbOf(const sensor_msgs::ImageConstPtr& msg, std::string& why) {
  namespace enc = sensor_msgs::image_encodings;
  if (msg->encoding != enc::RGB8 && msg->encoding != enc::BGR8 && msg->encoding != enc::RGBA8 &&
      msg->encoding != enc::BGRA8) {
    why = "unsupported encoding '" + msg->encoding + "' (expected rgb8, bgr8, rgba8 or bgra8)";
    return cv::Mat();
  }
  try {
    return marvis_msgs::imageFromMsg(msg, enc::RGB8);
  } catch (const std::invalid_argument& e) {
    why = std::string("cannot read the image: ") + e.what();
    return cv::Mat();
  }
}

}  // namespace marvis_lighting

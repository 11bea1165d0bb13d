// A nodelet's inputs, subscribed only while someone listens to one of its outputs (as
// image_proc and depth_image_proc do): a stage that nobody uses does no work, and its inputs
// cross no network. Every output is advertised with callback() / imageCallback() as its
// connect and disconnect callbacks; update() then subscribes or unsubscribes.
//
// Not for stages whose product is tf (the tracker) or a latched state: nobody "subscribes"
// to a transform.
#pragma once

#include <image_transport/single_subscriber_publisher.h>
#include <ros/ros.h>

#include <functional>
#include <mutex>
#include <string>

namespace marvis_msgs {

class LazyInputs {
 public:
  // `listened`: whether any output has a subscriber; `subscribe` / `unsubscribe` open and
  // shut the inputs. `node_name` (getName()) names the nodelet in the log.
  LazyInputs(std::string node_name, std::function<bool()> listened, std::function<void()> subscribe,
             std::function<void()> unsubscribe)
      : node_(node_name.substr(node_name.rfind('/') + 1)),
        listened_(std::move(listened)),
        subscribe_(std::move(subscribe)),
        unsubscribe_(std::move(unsubscribe)) {}

  // Held while the outputs are advertised, so that a connect callback on another thread waits
  // until the publishers it asks exist.
  std::unique_lock<std::mutex> hold() { return std::unique_lock<std::mutex>(mutex_); }

  void update() {
    std::lock_guard<std::mutex> lock(mutex_);
    const bool want = listened_();
    if (want == active_) return;
    active_ = want;
    if (want) {
      subscribe_();
      ROS_INFO("%s: an output has a subscriber: inputs subscribed", node_.c_str());
    } else {
      unsubscribe_();
      ROS_INFO("%s: nobody listens to its outputs: inputs unsubscribed, no work", node_.c_str());
    }
  }
  bool active() {
    std::lock_guard<std::mutex> lock(mutex_);
    return active_;
  }

  ros::SubscriberStatusCallback callback() {
    return [this](const ros::SingleSubscriberPublisher&) { update(); };
  }
  image_transport::SubscriberStatusCallback imageCallback() {
    return [this](const image_transport::SingleSubscriberPublisher&) { update(); };
  }

 private:
  std::string node_;
  std::function<bool()> listened_;
  std::function<void()> subscribe_, unsubscribe_;
  std::mutex mutex_;
  bool active_ = false;
};

}  // namespace marvis_msgs

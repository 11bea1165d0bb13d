// An image message's geometry checked against its data before anything looks at its pixels.
// cv_bridge trusts width, height and step: a message whose data is shorter than step x height
// (a malformed publisher, a corrupt bag) would be read past its end, and one that claims a huge
// size would be allocated. Every nodelet reads images through imageFromMsg or depthFromMsg
// (depth_image.h), which both check first.
#pragma once

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>

#include <cstddef>
#include <stdexcept>
#include <string>

namespace marvis_msgs {

// Largest image accepted, in pixels (64 Mpixel: no RGB-D or probe camera comes near).
constexpr std::size_t kMaxImagePixels = std::size_t(1) << 26;

// Throws std::invalid_argument saying what is wrong: an unknown encoding, an empty or huge
// image, a step shorter than a row, data shorter than step x height.
inline void checkImageMsg(const sensor_msgs::Image& msg, std::size_t max_pixels = kMaxImagePixels) {
  namespace enc = sensor_msgs::image_encodings;
  const std::string size = std::to_string(msg.width) + "x" + std::to_string(msg.height);
  if (msg.width == 0 || msg.height == 0) throw std::invalid_argument("empty image (" + size + ")");
  if (std::size_t(msg.width) * msg.height > max_pixels)
    throw std::invalid_argument("image of " + size + " pixels is larger than the " + std::to_string(max_pixels) +
                                " accepted");
  int channels = 0, bits = 0;
  try {
    channels = enc::numChannels(msg.encoding);
    bits = enc::bitDepth(msg.encoding);
  } catch (const std::exception&) {
    throw std::invalid_argument("unknown image encoding '" + msg.encoding + "'");
  }
  if (channels <= 0 || bits <= 0 || bits % 8 != 0)
    throw std::invalid_argument("image encoding '" + msg.encoding + "' is not a pixel format");
  const std::size_t row = std::size_t(msg.width) * channels * (bits / 8);
  if (msg.step < row)
    throw std::invalid_argument("image " + size + " " + msg.encoding + " with step " + std::to_string(msg.step) +
                                ", shorter than a row (" + std::to_string(row) + " bytes)");
  if (msg.data.size() < std::size_t(msg.step) * msg.height)
    throw std::invalid_argument("image " + size + " with step " + std::to_string(msg.step) + " has " +
                                std::to_string(msg.data.size()) + " bytes of data, fewer than step x height");
}

// The image in `encoding` (e.g. rgb8; empty: as it is), sharing the message's memory where no
// conversion is needed (cv_bridge::toCvShare). Throws std::invalid_argument on a malformed
// message or one cv_bridge cannot convert.
inline cv::Mat imageFromMsg(const sensor_msgs::ImageConstPtr& msg, const std::string& encoding = "") {
  checkImageMsg(*msg);
  try {
    return cv_bridge::toCvShare(msg, encoding)->image;
  } catch (const cv_bridge::Exception& e) {
    throw std::invalid_argument("cannot convert a " + msg->encoding + " image to " + encoding + ": " + e.what());
  } catch (const cv::Exception& e) {
    throw std::invalid_argument("cannot convert a " + msg->encoding + " image to " + encoding + ": " + e.what());
  }
}

}  // namespace marvis_msgs

// Depth images at the topic boundary, after REP 118: a 32FC1 image holds metres and NaN where
// there is no depth; a 16UC1 image holds millimetres and 0 where there is none. Inside, the
// libraries keep metres with 0 for "none" (their loops test d > 0). Every nodelet converts
// through these two functions, so that no topic carries a 0 in a float depth image and every
// input spelling of "none" (0, NaN, +-inf, negative) reads the same.
#pragma once

#include <boost/make_shared.hpp>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>

#include <opencv2/core.hpp>

#include "marvis_msgs/image_msg.h"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace marvis_msgs {

// Metres (CV_32FC1, 0 or less for no depth) -> a 32FC1 message with NaN where there is none.
inline sensor_msgs::ImagePtr depthToMsg(const std_msgs::Header& header, const cv::Mat& metres) {
  if (!metres.empty() && metres.type() != CV_32FC1) throw std::invalid_argument("depthToMsg: expected CV_32FC1 metres");
  auto msg = boost::make_shared<sensor_msgs::Image>();
  msg->header = header;
  msg->height = metres.rows;
  msg->width = metres.cols;
  msg->encoding = sensor_msgs::image_encodings::TYPE_32FC1;
  msg->is_bigendian = false;
  msg->step = static_cast<uint32_t>(metres.cols * sizeof(float));
  msg->data.resize(static_cast<std::size_t>(msg->step) * metres.rows);
  const float none = std::nanf("");
  for (int v = 0; v < metres.rows; ++v) {
    const float* in = metres.ptr<float>(v);
    float* out = reinterpret_cast<float*>(msg->data.data() + static_cast<std::size_t>(v) * msg->step);
    for (int u = 0; u < metres.cols; ++u) out[u] = in[u] > 0.f && std::isfinite(in[u]) ? in[u] : none;
  }
  return msg;
}

// A depth message (16UC1 mm or 32FC1 m) -> metres (CV_32FC1, a copy) with 0 where there is
// none. Throws std::invalid_argument naming the problem for another encoding, or an image that
// checkImageMsg refuses (empty or huge, a step shorter than a row, data shorter than step x
// height).
inline cv::Mat depthFromMsg(const sensor_msgs::Image& msg) {
  namespace enc = sensor_msgs::image_encodings;
  const bool millimetres = msg.encoding == enc::TYPE_16UC1 || msg.encoding == enc::MONO16;
  if (!millimetres && msg.encoding != enc::TYPE_32FC1)
    throw std::invalid_argument("depth encoding '" + msg.encoding + "' unsupported (16UC1 mm or 32FC1 m, REP 118)");
  checkImageMsg(msg);  // a size, step and data that agree, and no huge claim
  if (msg.is_bigendian) throw std::invalid_argument("big-endian depth images are unsupported");
  cv::Mat metres(static_cast<int>(msg.height), static_cast<int>(msg.width), CV_32FC1);
  for (int v = 0; v < metres.rows; ++v) {
    const uint8_t* row = msg.data.data() + static_cast<std::size_t>(v) * msg.step;
    float* out = metres.ptr<float>(v);
    for (int u = 0; u < metres.cols; ++u) {
      if (millimetres) {
        uint16_t mm;
        std::memcpy(&mm, row + 2 * u, 2);
        out[u] = mm * 0.001f;
      } else {
        float m;
        std::memcpy(&m, row + 4 * u, 4);
        out[u] = m > 0.f && std::isfinite(m) ? m : 0.f;
      }
    }
  }
  return metres;
}

}  // namespace marvis_msgs

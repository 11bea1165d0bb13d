// Fuzz target: a sensor_msgs/Image as any publisher could fill it (encoding, width, height,
// step and a data array of any length), read as the nodelets read colour (imageFromMsg) and
// depth (depthFromMsg): read in full, or refused with std::invalid_argument.
#include <marvis_msgs/depth_image.h>
#include <marvis_msgs/fuzz_target.h>
#include <marvis_msgs/image_msg.h>

#include <cmath>

namespace {

const char* const kEncodings[] = {"rgb8",  "bgr8", "rgba8", "bgra8", "mono8",       "mono16", "16UC1",
                                  "32FC1", "8UC3", "16UC3", "64FC1", "bayer_rggb8", "yuv422", "8SC1"};

sensor_msgs::ImagePtr imageFrom(marvis::fuzz::ByteReader& in) {
  auto msg = boost::make_shared<sensor_msgs::Image>();
  const uint8_t e = in.take<uint8_t>();
  msg->encoding = e < 240 ? kEncodings[e % (sizeof(kEncodings) / sizeof(kEncodings[0]))] : in.takeString(12);
  const bool small = in.take<uint8_t>() < 200;  // mostly sizes a test can fill, sometimes any
  msg->width = small ? in.take<uint8_t>() : in.take<uint32_t>();
  msg->height = small ? in.take<uint8_t>() : in.take<uint32_t>();
  msg->step = small ? in.take<uint16_t>() : in.take<uint32_t>();
  msg->is_bigendian = in.take<uint8_t>() & 1;
  msg->data = in.rest();
  return msg;
}

}  // namespace

MARVIS_FUZZ_TARGET {
  marvis::fuzz::ByteReader in(data, size);
  const sensor_msgs::ImageConstPtr msg = imageFrom(in);
  try {
    const cv::Mat rgb = marvis_msgs::imageFromMsg(msg, sensor_msgs::image_encodings::RGB8);
    MARVIS_FUZZ_CHECK(rgb.type() == CV_8UC3 && rgb.cols == int(msg->width) && rgb.rows == int(msg->height),
                      "colour of the message's size");
    volatile double sum = cv::sum(rgb)[0];  // every pixel read: out of bounds shows
    (void)sum;
  } catch (const std::invalid_argument&) {
  }
  try {
    const cv::Mat depth = marvis_msgs::depthFromMsg(*msg);
    MARVIS_FUZZ_CHECK(depth.type() == CV_32FC1 && depth.cols == int(msg->width) && depth.rows == int(msg->height),
                      "depth of the message's size");
    for (int v = 0; v < depth.rows; ++v)
      for (int u = 0; u < depth.cols; ++u)
        MARVIS_FUZZ_CHECK(std::isfinite(depth.at<float>(v, u)) && depth.at<float>(v, u) >= 0, "metres or 0");
  } catch (const std::invalid_argument&) {
  }
  return 0;
}

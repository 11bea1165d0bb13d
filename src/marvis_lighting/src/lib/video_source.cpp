#include "marvis_lighting/video_source.hpp"

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cctype>
#include <stdexcept>
#include <sys/stat.h>

namespace marvis_lighting {
namespace {

bool allDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

bool isRegularFile(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

}  // namespace

VideoSource::VideoSource(const VideoSourceConfig& c) : capture_(std::make_unique<cv::VideoCapture>()) {
  if (c.device.empty()) throw std::runtime_error("video source: no device given (an index, /dev/videoN or a file)");
  is_file_ = isRegularFile(c.device);
  bool opened = false;
  if (allDigits(c.device)) {
    opened = capture_->open(std::stoi(c.device), cv::CAP_V4L2);
    description_ = "camera " + c.device + " (V4L2)";
  } else {
    opened = capture_->open(c.device, is_file_ ? cv::CAP_ANY : cv::CAP_V4L2);
    description_ = (is_file_ ? "video file " : "camera ") + c.device;
  }
  if (!opened || !capture_->isOpened())
    throw std::runtime_error(
        "video source: cannot open " + description_ +
        (is_file_ ? " (not a video OpenCV can read?)" : " (not connected, busy, or no permission?)"));
  if (!is_file_) {
    capture_->set(cv::CAP_PROP_FRAME_WIDTH, c.width);
    capture_->set(cv::CAP_PROP_FRAME_HEIGHT, c.height);
    capture_->set(cv::CAP_PROP_FPS, c.fps);
    if (c.exposure >= 0) {
      capture_->set(cv::CAP_PROP_AUTO_EXPOSURE, 1);  // V4L2: manual
      capture_->set(cv::CAP_PROP_EXPOSURE, c.exposure);
    }
  }
  size_ = cv::Size(int(capture_->get(cv::CAP_PROP_FRAME_WIDTH)), int(capture_->get(cv::CAP_PROP_FRAME_HEIGHT)));
  fps_ = capture_->get(cv::CAP_PROP_FPS);
  if (!(fps_ > 0)) fps_ = c.fps;
}

VideoSource::~VideoSource() = default;

bool VideoSource::read(cv::Mat& rgb) {
  cv::Mat frame;
  if (!capture_->read(frame) || frame.empty()) return false;
  if (frame.type() == CV_8UC3)
    cv::cvtColor(frame, rgb, cv::COLOR_BGR2RGB);
  else if (frame.type() == CV_8UC1)
    cv::cvtColor(frame, rgb, cv::COLOR_GRAY2RGB);
  else if (frame.type() == CV_8UC4)
    cv::cvtColor(frame, rgb, cv::COLOR_BGRA2RGB);
  else
    return false;
  size_ = rgb.size();
  return true;
}

bool VideoSource::setExposure(double exposure) {
  if (is_file_ || !(exposure > 0)) return false;
  capture_->set(cv::CAP_PROP_AUTO_EXPOSURE, 1);  // V4L2: manual
  return capture_->set(cv::CAP_PROP_EXPOSURE, exposure);
}

bool VideoSource::rewind() { return is_file_ && capture_->set(cv::CAP_PROP_POS_FRAMES, 0); }

}  // namespace marvis_lighting

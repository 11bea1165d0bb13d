// Frames from an ordinary webcam (the light probe's camera) or a video file, through OpenCV's
// VideoCapture: a V4L2 device by index ("0") or path ("/dev/video2"), or a file. ROS-free;
// the ProbeCamera nodelet publishes what it reads.
#pragma once

#include <opencv2/core.hpp>

#include <memory>
#include <string>

namespace cv {
class VideoCapture;
}

namespace marvis_lighting {

struct VideoSourceConfig {
  std::string device = "0";  // index, device path or video file
  int width = 640, height = 480;
  double fps = 30;
  double exposure = -1;  // < 0: the camera's automatic exposure; else CAP_PROP_EXPOSURE's value
};

class VideoSource {
 public:
  // Throws std::runtime_error naming the device (and what it is) when it cannot be opened.
  explicit VideoSource(const VideoSourceConfig& config);
  ~VideoSource();
  VideoSource(const VideoSource&) = delete;
  VideoSource& operator=(const VideoSource&) = delete;

  // The next frame as RGB8 (CV_8UC3); false when the device gave none (unplugged, file end).
  bool read(cv::Mat& rgb);
  bool isFile() const { return is_file_; }
  // Manual exposure (CAP_PROP_EXPOSURE's unit, e.g. V4L2's 100 us steps); false for a file or
  // a camera that refuses it. A camera applies it a frame or two later.
  bool setExposure(double exposure);
  // Rewinds a file to its first frame (for looping); false for a device.
  bool rewind();
  cv::Size size() const { return size_; }
  double fps() const { return fps_; }
  const std::string& description() const { return description_; }

 private:
  std::unique_ptr<cv::VideoCapture> capture_;
  bool is_file_ = false;
  cv::Size size_;
  double fps_ = 0;
  std::string description_;
};

}  // namespace marvis_lighting

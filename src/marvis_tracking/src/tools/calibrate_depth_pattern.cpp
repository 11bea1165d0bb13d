// calibrate_depth_pattern: the depth sensor's fixed error per pixel from a recording of a flat
// wall (marvis_tracking/depth_pattern.hpp), saved for the Rectify nodelet's ~depth_pattern and
// the benchmarks' --depth-pattern. Record the raw depth while moving the camera slowly
// towards and away from a matt wall (0.5-1.1 m, tilting a little; the wall filling the view):
//   rosbag record -O wall.bag /camera/depth_registered/image_raw /camera/depth_registered/camera_info
//   rosrun marvis_tracking calibrate_depth_pattern --bag wall.bag --out kinect.depthpattern
#include "marvis_tracking/camera_calibration_msg.hpp"
#include "marvis_tracking/depth_pattern.hpp"

#include <marvis_msgs/image_msg.h>

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>

namespace {

const char* kUsage = R"(usage: calibrate_depth_pattern --bag BAG --out FILE [options]
  --depth TOPIC      raw depth (16UC1 mm or 32FC1 m)   [/camera/depth_registered/image_raw]
  --info TOPIC       its camera_info                   [/camera/depth_registered/camera_info]
  --min-walls N      views a pixel must be seen in to be calibrated   [20]
)";

[[noreturn]] void die(const std::string& message, int code = 2) {
  std::cerr << "calibrate_depth_pattern: " << message << "\n";
  std::exit(code);
}

}  // namespace

int main(int argc, char** argv) {
  std::string bag_path, out, depth_topic = "/camera/depth_registered/image_raw",
                             info_topic = "/camera/depth_registered/camera_info";
  int min_walls = 20;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      return 0;
    }
    if (i + 1 >= argc) die("option " + a + " needs a value\n" + kUsage);
    const std::string v = argv[++i];
    if (a == "--bag") bag_path = v;
    else if (a == "--out") out = v;
    else if (a == "--depth") depth_topic = v;
    else if (a == "--info") info_topic = v;
    else if (a == "--min-walls") {
      try {
        min_walls = std::stoi(v);
      } catch (const std::exception&) {
        die("--min-walls takes a number");
      }
    } else
      die("unknown option " + a + "\n" + kUsage);
  }
  if (bag_path.empty() || out.empty()) die(std::string("--bag and --out are required\n") + kUsage);

  rosbag::Bag bag;
  try {
    bag.open(bag_path, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    die("cannot read bag " + bag_path + ": " + e.what());
  }
  std::optional<marvis_tracking::DepthPatternCalibrator> calibrator;
  int images = 0, refused = 0;
  double z_sum = 0;
  rosbag::View view(bag, rosbag::TopicQuery({depth_topic, info_topic}));
  for (const rosbag::MessageInstance& m : view) {
    if (m.getTopic() == info_topic) {
      if (calibrator) continue;
      const auto info = m.instantiate<sensor_msgs::CameraInfo>();
      if (!info) continue;
      auto made = marvis_tracking::DepthPatternCalibrator::create(marvis_tracking::calibrationOf(*info));
      if (!made) die("camera_info on " + info_topic + ": " + made.error());
      calibrator = std::move(made.value());
      continue;
    }
    const auto msg = m.instantiate<sensor_msgs::Image>();
    if (!msg || !calibrator) continue;  // depth before the first camera_info waits for none
    ++images;
    cv::Mat depth;
    try {
      namespace enc = sensor_msgs::image_encodings;
      if (msg->encoding != enc::TYPE_16UC1 && msg->encoding != enc::TYPE_32FC1)
        throw std::runtime_error("encoding " + msg->encoding + " (16UC1 mm or 32FC1 m)");
      depth = marvis_msgs::imageFromMsg(msg);  // size, step and data checked before reading
    } catch (const std::exception& e) {
      ++refused;
      std::cerr << "calibrate_depth_pattern: image " << images << " skipped: " << e.what() << "\n";
      continue;
    }
    const auto fit = calibrator->add(depth);
    if (!fit) {
      ++refused;
      std::cerr << "calibrate_depth_pattern: image " << images << " skipped: " << fit.error() << "\n";
      continue;
    }
    z_sum += fit.value().distance_m;
    if (calibrator->walls() % 60 == 0)
      std::printf("calibrate_depth_pattern: %d walls (last at %.3f m, %.1f deg, %.2f mm RMS about its plane)\n",
                  calibrator->walls(), fit.value().distance_m, fit.value().tilt_deg, fit.value().rms_mm);
  }
  if (!calibrator) die("no camera_info on " + info_topic + " in " + bag_path);
  const auto pattern = calibrator->finish(min_walls);
  if (!pattern) die(pattern.error());
  const auto saved = marvis_tracking::saveDepthPattern(pattern.value(), out);
  if (!saved) die(saved.error());
  // How large the pattern is: its spread over the image at the walls' mean distance.
  const marvis_tracking::DepthPattern& p = pattern.value();
  const float z = float(z_sum / std::max(1, calibrator->walls()));
  double sum = 0, sum2 = 0;
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x) {
      const double e = p.errorAt(x, y, z);
      sum += e, sum2 += e * e;
    }
  const double n = double(p.width) * p.height, mean = sum / n;
  std::printf(
      "calibrate_depth_pattern: wrote %s from %d walls of %d images (%d refused), %.2f-%.2f m; the pattern at %.2f "
      "m: %.3f mm standard deviation\n",
      out.c_str(), calibrator->walls(), images, refused, p.z_min_m, p.z_max_m, z,
      1000.0 * std::sqrt(std::max(0.0, sum2 / n - mean * mean)));
  return 0;
}

#include "marvis_tracking/capture_config.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "marvis_tracking/device_id.hpp"

namespace marvis_tracking {
namespace {

struct Size {
  int width;
  int height;
};

// Sizes that OpenNI2 Kinect-class sensors (PS1080, Kinect via libfreenect) offer; the device
// itself decides at open() which of them it really supports.
constexpr Size kColourSizes[] = {{160, 120}, {320, 240}, {640, 480}, {1280, 960}, {1280, 1024}};
constexpr Size kDepthSizes[] = {{160, 120}, {320, 240}, {640, 480}};
constexpr int kFrameRates[] = {15, 25, 30, 60};

template <std::size_t N>
std::string listSizes(const Size (&sizes)[N]) {
  std::ostringstream out;
  for (std::size_t i = 0; i < N; ++i) out << (i ? ", " : "") << sizes[i].width << 'x' << sizes[i].height;
  return out.str();
}

template <std::size_t N>
bool contains(const Size (&sizes)[N], const StreamMode& mode) {
  return std::any_of(std::begin(sizes), std::end(sizes),
                     [&](const Size& s) { return s.width == mode.width && s.height == mode.height; });
}

template <std::size_t N>
void checkMode(const char* stream, const StreamMode& mode, const Size (&sizes)[N], std::vector<std::string>& errors) {
  std::ostringstream size;
  size << mode.width << 'x' << mode.height;
  if (!contains(sizes, mode))
    errors.push_back(std::string(stream) + " size " + size.str() + " is not one OpenNI2 sensors offer (" +
                     listSizes(sizes) + ")");
  if (std::find(std::begin(kFrameRates), std::end(kFrameRates), mode.fps) == std::end(kFrameRates))
    errors.push_back(std::string(stream) + " frame rate " + std::to_string(mode.fps) +
                     " fps is not supported (15, 25, 30 or 60)");
}

void checkFrameId(const char* what, const std::string& frame_id, std::vector<std::string>& errors) {
  if (frame_id.empty())
    errors.push_back(std::string(what) + " is empty");
  else if (frame_id.front() == '/')
    errors.push_back(std::string(what) + " '" + frame_id + "' starts with '/', which tf2 rejects");
}

// camera_info_manager accepts "", file:///abs/path and package://pkg/path.
void checkCameraInfoUrl(const char* what, const std::string& url, std::vector<std::string>& errors) {
  if (url.empty()) return;
  const std::string file_scheme = "file://";
  if (url.rfind(file_scheme, 0) == 0) {
    const std::string path = url.substr(file_scheme.size());
    const bool has_substitution = path.find("${") != std::string::npos;  // ${NAME}, ${ROS_HOME}
    if (!has_substitution && !std::filesystem::exists(path))
      errors.push_back(std::string(what) + " '" + url + "': calibration file '" + path + "' does not exist");
    else if (!has_substitution)
      if (const std::string problem = calibrationFileProblem(path); !problem.empty())
        errors.push_back(std::string(what) + " '" + url + "': " + problem);
    return;
  }
  if (url.rfind("package://", 0) != 0)
    errors.push_back(std::string(what) + " '" + url +
                     "' is not a camera_info_manager URL (file:///path/cal.yaml or "
                     "package://pkg/path/cal.yaml)");
}

void checkDeviceId(const std::string& device_id, std::vector<std::string>& errors) {
  const auto id = parseDeviceId(device_id);
  if (!id) {
    errors.push_back(id.error());
    return;
  }
  if (id.value().kind == DeviceIdKind::PlaybackFile && !std::filesystem::exists(id.value().text))
    errors.push_back("device_id '" + device_id + "': playback file '" + id.value().text + "' does not exist");
}

void checkTiming(const CaptureConfig& c, std::vector<std::string>& errors) {
  if (!(c.retry_period_s > 0.0) || !std::isfinite(c.retry_period_s))
    errors.push_back("retry_period " + std::to_string(c.retry_period_s) + " s must be a positive number of seconds");
  if (!(c.frame_timeout_s > 0.0) || !std::isfinite(c.frame_timeout_s))
    errors.push_back("frame_timeout " + std::to_string(c.frame_timeout_s) + " s must be a positive number of seconds");
  // A tolerance of a whole frame period could pair a frame with its partner's neighbour.
  const double frame_period_s = 1.0 / std::max({c.colour.fps, c.depth.fps, 1});
  if (!(c.sync_tolerance_s >= 0.0) || c.sync_tolerance_s >= frame_period_s)
    errors.push_back("sync_tolerance " + std::to_string(c.sync_tolerance_s) +
                     " s must be at least 0 and below one frame period (" + std::to_string(frame_period_s) + " s)");
}

}  // namespace

std::vector<std::string> CaptureConfig::validate() const {
  std::vector<std::string> errors;
  checkDeviceId(device_id, errors);
  checkMode("colour", colour, kColourSizes, errors);
  checkMode("depth", depth, kDepthSizes, errors);
  // Registered depth is published with the colour camera's intrinsics, so sizes must match.
  if (depth_registration && (colour.width != depth.width || colour.height != depth.height))
    errors.push_back("depth_registration needs depth and colour of the same size (depth " +
                     std::to_string(depth.width) + 'x' + std::to_string(depth.height) + ", colour " +
                     std::to_string(colour.width) + 'x' + std::to_string(colour.height) + ")");
  checkFrameId("colour frame id", colour_frame_id, errors);
  checkFrameId("depth frame id", depth_frame_id, errors);
  checkCameraInfoUrl("rgb_camera_info_url", colour_camera_info_url, errors);
  checkCameraInfoUrl("depth_camera_info_url", depth_camera_info_url, errors);
  checkTiming(*this, errors);
  return errors;
}

std::string joinErrors(const std::vector<std::string>& errors) {
  std::string joined;
  for (const auto& error : errors) joined += (joined.empty() ? "" : "; ") + error;
  return joined;
}

std::string calibrationFileProblem(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext != ".yaml" && ext != ".yml") return "";  // camera_calibration_parsers' .ini reader has no such assert
  try {
    const YAML::Node root = YAML::LoadFile(path);
    if (!root.IsMap()) return "calibration file '" + path + "' is not a YAML map of a camera's calibration";
    const struct {
      const char* key;
      int rows, cols;
    } matrices[] = {{"camera_matrix", 3, 3}, {"rectification_matrix", 3, 3}, {"projection_matrix", 3, 4}};
    for (const auto& m : matrices) {
      const YAML::Node node = root[m.key];
      if (!node) continue;
      const std::string shape = std::to_string(m.rows) + "x" + std::to_string(m.cols);
      if (!node.IsMap() || !node["rows"] || !node["cols"])
        return "calibration file '" + path + "': " + m.key + " needs rows, cols and data (" + shape + ")";
      const int rows = node["rows"].as<int>(), cols = node["cols"].as<int>();
      if (rows != m.rows || cols != m.cols)
        return "calibration file '" + path + "': " + m.key + " is " + std::to_string(rows) + "x" +
               std::to_string(cols) + ", a calibration's is " + shape;
    }
  } catch (const YAML::Exception& e) {
    return "calibration file '" + path + "' cannot be read as YAML: " + e.what();
  }
  return "";
}

}  // namespace marvis_tracking

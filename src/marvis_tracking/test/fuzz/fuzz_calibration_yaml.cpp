// Fuzz target: a calibration file as the capture nodelet takes it: checked by
// calibrationFileProblem (capture_config.hpp) and, when accepted, read by
// camera_calibration_parsers as camera_info_manager reads a file:// URL; then the camera_info
// it gives used as the nodelets use it (fuzz_camera_info.hpp).
#include <camera_calibration_parsers/parse.h>

#include "fuzz_camera_info.hpp"
#include "marvis_tracking/capture_config.hpp"

MARVIS_FUZZ_TARGET {
  const marvis::fuzz::InputFile file(data, size, ".yaml");
  std::string name;
  sensor_msgs::CameraInfo info;
  if (!marvis_tracking::calibrationFileProblem(file.path()).empty()) return 0;  // refused, saying why
  try {
    if (!camera_calibration_parsers::readCalibration(file.path(), name, info)) return 0;
  } catch (const std::exception&) {  // the parser's own exceptions: camera_info_manager catches them too
    return 0;
  }
  marvis_tracking::fuzz::useCameraInfo(info);
  return 0;
}

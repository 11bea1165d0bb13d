#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "marvis_tracking/capture_config.hpp"

using marvis_tracking::CaptureConfig;

namespace {

// True when exactly one error was found and it mentions `fragment`.
::testing::AssertionResult onlyErrorMentions(const CaptureConfig& config, const std::string& fragment) {
  const auto errors = config.validate();
  if (errors.size() != 1)
    return ::testing::AssertionFailure() << errors.size() << " errors: " << marvis_tracking::joinErrors(errors);
  if (errors.front().find(fragment) == std::string::npos)
    return ::testing::AssertionFailure() << "'" << errors.front() << "' lacks '" << fragment << "'";
  return ::testing::AssertionSuccess();
}

}  // namespace

TEST(CaptureConfig, DefaultsAreTheSpecsKinectSetupAndValid) {
  const CaptureConfig config;
  EXPECT_EQ(config.colour.width, 640);
  EXPECT_EQ(config.colour.height, 480);
  EXPECT_EQ(config.depth.fps, 30);
  EXPECT_TRUE(config.depth_registration);
  EXPECT_EQ(config.colour_frame_id, "camera_rgb_optical_frame");
  EXPECT_EQ(config.depth_frame_id, "camera_depth_optical_frame");
  EXPECT_TRUE(config.validate().empty()) << marvis_tracking::joinErrors(config.validate());
}

TEST(CaptureConfig, RejectsSizesNoSensorOffers) {
  CaptureConfig config;
  config.depth_registration = false;
  config.depth.width = 641;
  EXPECT_TRUE(onlyErrorMentions(config, "depth size 641x480"));
  config = CaptureConfig{};
  config.colour.height = 0;
  config.depth_registration = false;
  EXPECT_TRUE(onlyErrorMentions(config, "colour size 640x0"));
}

TEST(CaptureConfig, RejectsUnsupportedFrameRates) {
  CaptureConfig config;
  config.colour.fps = 29;
  EXPECT_TRUE(onlyErrorMentions(config, "colour frame rate 29 fps"));
}

TEST(CaptureConfig, RegistrationNeedsEqualSizes) {
  CaptureConfig config;
  config.depth.width = 320;
  config.depth.height = 240;
  EXPECT_TRUE(onlyErrorMentions(config, "depth_registration needs depth and colour of the same size"));
  config.depth_registration = false;
  EXPECT_TRUE(config.validate().empty());
}

TEST(CaptureConfig, RejectsAMissingPlaybackFileAndBadDeviceIds) {
  CaptureConfig config;
  config.device_id = "/nonexistent/recording.oni";
  EXPECT_TRUE(onlyErrorMentions(config, "playback file '/nonexistent/recording.oni' does not exist"));
  config.device_id = "#0";
  EXPECT_TRUE(onlyErrorMentions(config, "device number from 1"));
}

TEST(CaptureConfig, AcceptsAnExistingPlaybackFile) {
  const std::string path = ::testing::TempDir() + "capture_config_test.oni";
  std::ofstream(path) << "not really a recording";
  CaptureConfig config;
  config.device_id = path;
  EXPECT_TRUE(config.validate().empty());
  std::remove(path.c_str());
}

TEST(CaptureConfig, ChecksCameraInfoUrls) {
  CaptureConfig config;
  config.colour_camera_info_url = "/home/me/rgb.yaml";
  EXPECT_TRUE(onlyErrorMentions(config, "not a camera_info_manager URL"));
  config.colour_camera_info_url = "file:///nonexistent/rgb.yaml";
  EXPECT_TRUE(onlyErrorMentions(config, "calibration file '/nonexistent/rgb.yaml' does not exist"));
  config.colour_camera_info_url = "package://marvis_tracking/config/rgb.yaml";
  config.depth_camera_info_url = "file://${ROS_HOME}/camera_info/${NAME}.yaml";
  EXPECT_TRUE(config.validate().empty());
}

// camera_calibration_parsers asserts (aborting the process) on a matrix of the wrong shape:
// such a file is refused first, naming the matrix (found by fuzz_calibration_yaml).
TEST(CaptureConfig, CalibrationFilesThatWouldAbortTheParserAreRefused) {
  const std::string path = ::testing::TempDir() + "/marvis_calibration.yaml";
  const auto write = [&](const std::string& projection) {
    std::ofstream(path) << "image_width: 640\nimage_height: 480\ncamera_name: rgb\n"
                        << "camera_matrix: {rows: 3, cols: 3, data: [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1]}\n"
                        << "distortion_model: plumb_bob\n"
                        << "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n"
                        << projection;
  };
  write("projection_matrix: {rows: 3, cols: 4, data: [525, 0, 319.5, 0, 0, 525, 239.5, 0, 0, 0, 1, 0]}\n");
  EXPECT_EQ(marvis_tracking::calibrationFileProblem(path), "");
  CaptureConfig config;
  config.colour_camera_info_url = "file://" + path;
  EXPECT_TRUE(config.validate().empty());
  write("projection_matrix: {rows: 3, cols: 6, data: [525, 0, 319.5, 0, 0, 525, 239.5, 0, 0, 0, 1, 0]}\n");
  EXPECT_NE(marvis_tracking::calibrationFileProblem(path).find("projection_matrix is 3x6, a calibration's is 3x4"),
            std::string::npos)
      << marvis_tracking::calibrationFileProblem(path);
  EXPECT_TRUE(onlyErrorMentions(config, "projection_matrix is 3x6"));
  write("projection_matrix: {rows: [3, cols: 4\n");
  EXPECT_NE(marvis_tracking::calibrationFileProblem(path).find("cannot be read as YAML"), std::string::npos);
  std::remove(path.c_str());
}

TEST(CaptureConfig, ChecksFrameIdsAndTiming) {
  CaptureConfig config;
  config.colour_frame_id = "/camera_rgb_optical_frame";
  EXPECT_TRUE(onlyErrorMentions(config, "starts with '/'"));
  config = CaptureConfig{};
  config.retry_period_s = 0.0;
  EXPECT_TRUE(onlyErrorMentions(config, "retry_period"));
  config = CaptureConfig{};
  config.sync_tolerance_s = 0.034;  // a whole frame period at 30 fps
  EXPECT_TRUE(onlyErrorMentions(config, "below one frame period"));
}

TEST(CaptureConfig, ReportsEveryProblemAtOnce) {
  CaptureConfig config;
  config.colour.fps = 7;
  config.depth.fps = 8;
  config.depth_frame_id.clear();
  EXPECT_EQ(config.validate().size(), 3u);
}

// Runs the real OpenNI2 runtime on a machine without a camera (CI): the wrapper must explain
// every failure and never crash. Skipped where a device is attached.
#include <OpenNI.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <memory>

#include "marvis_tracking/openni2_device.hpp"

using marvis_tracking::CaptureConfig;
using marvis_tracking::OpenNI2Device;
using marvis_tracking::ReadStatus;

namespace {

bool aDeviceIsAttached() {
  OpenNI2Device device;
  auto devices = device.listDevices(false);
  return devices.ok() && !devices.value().empty();
}

#define SKIP_IF_A_DEVICE_IS_ATTACHED() \
  if (aDeviceIsAttached()) GTEST_SKIP() << "an OpenNI2 device is attached"

::testing::AssertionResult mentions(const std::string& text, const std::string& fragment) {
  if (text.find(fragment) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "'" << text << "' lacks '" << fragment << "'";
}

}  // namespace

TEST(OpenNI2Device, ListsNoDevicesWithoutFailing) {
  SKIP_IF_A_DEVICE_IS_ATTACHED();
  OpenNI2Device device;
  auto devices = device.listDevices(true);
  ASSERT_TRUE(devices.ok()) << devices.error();
  EXPECT_TRUE(devices.value().empty());
}

TEST(OpenNI2Device, OpeningTheFirstDeviceWithoutOneSaysSo) {
  SKIP_IF_A_DEVICE_IS_ATTACHED();
  OpenNI2Device device;
  auto opened = device.open(CaptureConfig{});  // device_id "" = #1
  ASSERT_FALSE(opened.ok());
  EXPECT_TRUE(mentions(opened.error(), "no OpenNI2 device found"));
  EXPECT_TRUE(mentions(opened.error(), "first device"));
  EXPECT_TRUE(mentions(opened.error(), "0 devices connected"));
  EXPECT_FALSE(device.isOpen());
  const auto read = device.readFrame(10);
  EXPECT_EQ(read.status, ReadStatus::Failed);
  EXPECT_TRUE(mentions(read.error, "no device is open"));
}

TEST(OpenNI2Device, UnknownSerialSaysWhatWasLookedFor) {
  SKIP_IF_A_DEVICE_IS_ATTACHED();
  OpenNI2Device device;
  CaptureConfig config;
  config.device_id = "A00365A10630110A";
  auto opened = device.open(config);
  ASSERT_FALSE(opened.ok());
  EXPECT_TRUE(mentions(opened.error(), "serial number 'A00365A10630110A'"));
}

TEST(OpenNI2Device, MissingRecordingIsNamed) {
  OpenNI2Device device;
  CaptureConfig config;
  config.device_id = "/nonexistent/head.oni";
  auto opened = device.open(config);
  ASSERT_FALSE(opened.ok());
  EXPECT_TRUE(mentions(opened.error(), "'/nonexistent/head.oni'"));
  EXPECT_TRUE(mentions(opened.error(), "no such file"));
}

TEST(OpenNI2Device, AFileThatIsNoRecordingIsRefusedByOpenNI) {
  const std::string path = ::testing::TempDir() + "not_a_recording.oni";
  std::ofstream(path) << "this is not an OpenNI recording";
  OpenNI2Device device;
  CaptureConfig config;
  config.device_id = path;
  auto opened = device.open(config);
  std::remove(path.c_str());
  ASSERT_FALSE(opened.ok());
  EXPECT_TRUE(mentions(opened.error(), "cannot open the playback file '" + path + "'"));
  EXPECT_FALSE(device.isOpen());
}

TEST(OpenNI2Device, SeveralInstancesShareOpenNI) {
  SKIP_IF_A_DEVICE_IS_ATTACHED();
  auto first = std::make_unique<OpenNI2Device>();
  {
    OpenNI2Device second;
    EXPECT_TRUE(second.listDevices(false).ok());
  }
  // The second instance's end must not shut OpenNI2 down under the first.
  auto opened = first->open(CaptureConfig{});
  ASSERT_FALSE(opened.ok());
  EXPECT_TRUE(mentions(opened.error(), "0 devices connected"));
}

// OpenNI2's own test driver (libDummyDevice) offers a device under the URI "Dummy" once asked
// for it: 320x240 depth and RGB at 30 Hz with equal timestamps, no registration, no FOV.
// It lets the streaming path run without hardware.
class DummyDevice : public ::testing::Test {
 protected:
  void SetUp() override {
    SKIP_IF_A_DEVICE_IS_ATTACHED();  // "#1" below must be the dummy
    // OpenNI2 is initialised by `device`; opening "Dummy" once makes the driver list it.
    openni::Device probe;
    if (probe.open("Dummy") != openni::STATUS_OK) GTEST_SKIP() << "OpenNI2's DummyDevice driver is not installed";
    probe.close();
    config.device_id = "#1";
    config.colour = {320, 240, 30};
    config.depth = {320, 240, 30};
  }

  // The driver cannot stop a frame thread that has not started yet, and such a thread would
  // outlive OpenNI2's shutdown: see a frame of each stream before closing.
  void waitForBothStreams() {
    bool depth_seen = false, colour_seen = false;
    for (int i = 0; i < 100 && !(depth_seen && colour_seen); ++i) {
      const auto read = device.readFrame(100);
      ASSERT_NE(read.status, ReadStatus::Failed) << read.error;
      if (read.status != ReadStatus::Frame) continue;
      (read.kind == marvis_tracking::StreamKind::Depth ? depth_seen : colour_seen) = true;
    }
    ASSERT_TRUE(depth_seen && colour_seen);
  }

  OpenNI2Device device;
  CaptureConfig config;
};

TEST_F(DummyDevice, OpensListsAndReportsWhatItCouldNotHonour) {
  auto devices = device.listDevices(true);
  ASSERT_TRUE(devices.ok());
  ASSERT_EQ(devices.value().size(), 1u);
  EXPECT_EQ(devices.value()[0].uri, "Dummy");

  auto opened = device.open(config);
  ASSERT_TRUE(opened.ok()) << opened.error();
  const auto& d = opened.value();
  EXPECT_TRUE(device.isOpen());
  EXPECT_EQ(d.device.uri, "Dummy");
  EXPECT_FALSE(d.is_playback);
  EXPECT_FALSE(d.depth_registered);  // the driver cannot register
  EXPECT_EQ(d.depth_mode.width, 320);
  EXPECT_EQ(d.colour_mode.height, 240);
  // No field of view from this driver: the nominal intrinsics, scaled to 320x240.
  EXPECT_DOUBLE_EQ(d.colour_intrinsics.fx, 262.5);
  EXPECT_DOUBLE_EQ(d.depth_intrinsics.cx, 160.0);
  std::string warnings;
  for (const auto& w : d.warnings) warnings += w + "\n";
  EXPECT_TRUE(mentions(warnings, "cannot turn depth-to-colour registration on"));
  EXPECT_TRUE(mentions(warnings, "no usable field of view"));
  waitForBothStreams();
  device.close();
  EXPECT_FALSE(device.isOpen());
}

TEST_F(DummyDevice, RefusesAModeTheDeviceLacksAndNamesWhatItHas) {
  config.colour = {640, 480, 30};
  config.depth = {640, 480, 30};
  auto opened = device.open(config);
  ASSERT_FALSE(opened.ok());
  EXPECT_TRUE(mentions(opened.error(), "depth mode 640x480@30 is not offered"));
  EXPECT_TRUE(mentions(opened.error(), "it offers 320x240@30"));
  EXPECT_FALSE(device.isOpen());
}

TEST_F(DummyDevice, StreamsFramesThatPairByTimestamp) {
  ASSERT_TRUE(device.open(config).ok());
  marvis_tracking::FramePairer pairer(15000);
  int depth_frames = 0, colour_frames = 0, pairs = 0;
  for (int i = 0; i < 200 && pairs < 5; ++i) {
    const auto read = device.readFrame(200);
    ASSERT_NE(read.status, ReadStatus::Failed) << read.error;
    if (read.status != ReadStatus::Frame) continue;
    if (read.kind == marvis_tracking::StreamKind::Depth) {
      ++depth_frames;
      EXPECT_EQ(read.frame.image.type(), CV_16UC1);
      EXPECT_EQ(read.frame.image.at<std::uint16_t>(0, 5), 2000);  // the driver's top row, in mm
      if (pairer.addDepth(read.frame)) ++pairs;
    } else {
      ++colour_frames;
      EXPECT_EQ(read.frame.image.type(), CV_8UC3);
      EXPECT_EQ(read.frame.image.cols, 320);
      if (pairer.addColour(read.frame)) ++pairs;
    }
  }
  EXPECT_GE(depth_frames, 5);
  EXPECT_GE(colour_frames, 5);
  EXPECT_GE(pairs, 5);
}

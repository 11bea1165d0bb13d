#include <gtest/gtest.h>

#include "marvis_tracking/device_id.hpp"

using marvis_tracking::DeviceEntry;
using marvis_tracking::DeviceId;
using marvis_tracking::DeviceIdKind;
using marvis_tracking::parseDeviceId;
using marvis_tracking::selectDevice;

namespace {

DeviceId parsed(const std::string& text) {
  auto id = parseDeviceId(text);
  EXPECT_TRUE(id.ok()) << id.error();
  return id.ok() ? id.value() : DeviceId{};
}

const std::vector<DeviceEntry> kTwoDevices = {
    {"1d27/0601@1/4", "A00365A10630110A", "PrimeSense PS1080"},
    {"1d27/0601@2/5", "1208180087", "PrimeSense PS1080"},
};

}  // namespace

TEST(ParseDeviceId, EmptyAndHashOneMeanTheFirstDevice) {
  EXPECT_EQ(parsed("").kind, DeviceIdKind::Index);
  EXPECT_EQ(parsed("").index, 1);
  EXPECT_EQ(parsed("#1").index, 1);
  EXPECT_EQ(parsed("#3").kind, DeviceIdKind::Index);
  EXPECT_EQ(parsed("#3").index, 3);
}

TEST(ParseDeviceId, RejectsHashWithoutAPositiveNumber) {
  for (const std::string bad : {"#", "#0", "#x", "#-1", "#1a"}) {
    auto id = parseDeviceId(bad);
    EXPECT_FALSE(id.ok()) << bad;
    EXPECT_NE(id.error().find("'" + bad + "'"), std::string::npos) << id.error();
  }
}

TEST(ParseDeviceId, OniFilesAreRecordingsEvenWithSlashes) {
  EXPECT_EQ(parsed("/data/head.oni").kind, DeviceIdKind::PlaybackFile);
  EXPECT_EQ(parsed("head.ONI").kind, DeviceIdKind::PlaybackFile);
  EXPECT_EQ(parsed("/data/head.oni").text, "/data/head.oni");
}

TEST(ParseDeviceId, UrisAndSerials) {
  EXPECT_EQ(parsed("1d27/0601@2/5").kind, DeviceIdKind::Uri);
  EXPECT_EQ(parsed("2@5").kind, DeviceIdKind::Uri);
  EXPECT_EQ(parsed("usb\\1").kind, DeviceIdKind::Uri);
  EXPECT_EQ(parsed("A00365A10630110A").kind, DeviceIdKind::Serial);
  EXPECT_EQ(parsed("A00365A10630110A").text, "A00365A10630110A");
}

TEST(SelectDevice, FirstAndNthDevice) {
  EXPECT_EQ(selectDevice(parsed(""), kTwoDevices).value().uri, "1d27/0601@1/4");
  EXPECT_EQ(selectDevice(parsed("#2"), kTwoDevices).value().uri, "1d27/0601@2/5");
}

TEST(SelectDevice, NoDeviceSaysWhatWasLookedForAndHowManyWereFound) {
  auto chosen = selectDevice(parsed(""), {});
  ASSERT_FALSE(chosen.ok());
  EXPECT_NE(chosen.error().find("no OpenNI2 device found"), std::string::npos) << chosen.error();
  EXPECT_NE(chosen.error().find("first device"), std::string::npos) << chosen.error();
  EXPECT_NE(chosen.error().find("0 devices connected"), std::string::npos) << chosen.error();
}

TEST(SelectDevice, IndexOutOfRange) {
  auto chosen = selectDevice(parsed("#3"), kTwoDevices);
  ASSERT_FALSE(chosen.ok());
  EXPECT_NE(chosen.error().find("device #3"), std::string::npos) << chosen.error();
  EXPECT_NE(chosen.error().find("only 2 devices connected"), std::string::npos) << chosen.error();
}

TEST(SelectDevice, BySerial) {
  EXPECT_EQ(selectDevice(parsed("1208180087"), kTwoDevices).value().uri, "1d27/0601@2/5");
  auto missing = selectDevice(parsed("B00000"), kTwoDevices);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().find("serial number 'B00000'"), std::string::npos) << missing.error();
  EXPECT_NE(missing.error().find("'A00365A10630110A', '1208180087'"), std::string::npos) << missing.error();
}

TEST(SelectDevice, ByWholeUriOrUniqueSuffix) {
  EXPECT_EQ(selectDevice(parsed("1d27/0601@1/4"), kTwoDevices).value().serial, "A00365A10630110A");
  EXPECT_EQ(selectDevice(parsed("@2/5"), kTwoDevices).value().serial, "1208180087");
  auto missing = selectDevice(parsed("1d27/0601@3/1"), kTwoDevices);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().find("URI '1d27/0601@3/1'"), std::string::npos) << missing.error();
  const std::vector<DeviceEntry> same_suffix = {{"a/1@2/5", "", ""}, {"b/1@2/5", "", ""}};
  auto ambiguous = selectDevice(parsed("1@2/5"), same_suffix);
  ASSERT_FALSE(ambiguous.ok());
  EXPECT_NE(ambiguous.error().find("matches 2 devices"), std::string::npos) << ambiguous.error();
}

TEST(SelectDevice, PlaybackFileNeedsNoConnectedDevice) {
  auto chosen = selectDevice(parsed("/data/head.oni"), {});
  ASSERT_TRUE(chosen.ok()) << chosen.error();
  EXPECT_EQ(chosen.value().uri, "/data/head.oni");
}

// An OpenNI2 RGB-D device: depth in millimetres and RGB colour, optionally registered and
// frame-synchronised. ROS-free; every failure comes back as a sentence, never as an
// exception or a crash, so that a caller can log it and retry.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "marvis_tracking/camera_intrinsics.hpp"
#include "marvis_tracking/capture_config.hpp"
#include "marvis_tracking/device_id.hpp"
#include "marvis_tracking/frame_pairer.hpp"
#include "marvis_tracking/result.hpp"

namespace marvis_tracking {

// What open() found out about the device it opened.
struct OpenedDevice {
  DeviceEntry device;
  bool is_playback = false;
  bool depth_registered = false;  // depth is in the colour camera's frame and intrinsics
  StreamMode colour_mode;         // the modes really running (a recording has its own)
  StreamMode depth_mode;
  PinholeCamera colour_intrinsics;  // from the driver's field of view
  PinholeCamera depth_intrinsics;
  std::vector<std::string> warnings;  // settings the device could not honour
};

enum class StreamKind { Depth, Colour };
enum class ReadStatus { Frame, Timeout, Failed };

struct ReadResult {
  ReadStatus status = ReadStatus::Timeout;
  StreamKind kind = StreamKind::Depth;
  TimedFrame frame;   // for ReadStatus::Frame
  std::string error;  // for ReadStatus::Failed: the device should be closed
};

class OpenNI2Device {
 public:
  OpenNI2Device();  // initialises OpenNI2 (shared, reference-counted within the process)
  ~OpenNI2Device();
  OpenNI2Device(const OpenNI2Device&) = delete;
  OpenNI2Device& operator=(const OpenNI2Device&) = delete;

  // The devices attached now. read_serials opens each one to ask, which takes a moment.
  Result<std::vector<DeviceEntry>> listDevices(bool read_serials) const;

  // Opens the device that config.device_id names, sets the modes and starts both streams.
  // On failure nothing stays open.
  Result<OpenedDevice> open(const CaptureConfig& config);
  void close();
  bool isOpen() const;

  // Waits up to timeout_ms for the next frame of either stream.
  ReadResult readFrame(int timeout_ms);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace marvis_tracking

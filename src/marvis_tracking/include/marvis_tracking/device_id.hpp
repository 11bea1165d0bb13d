// Which OpenNI2 device to open, named as openni2_camera's device_id parameter does:
//   "" or "#1"         the first device, "#N" the N-th (1-based)
//   "path/file.oni"    a recording, played back through the same Device::open call
//   containing @ / or \   an OpenNI URI, e.g. "1d27/0601@2/5"; a unique suffix ("@2/5")
//                      also matches
//   anything else      a serial number
#pragma once

#include <string>
#include <vector>

#include "marvis_tracking/result.hpp"

namespace marvis_tracking {

enum class DeviceIdKind { Index, PlaybackFile, Uri, Serial };

struct DeviceId {
  DeviceIdKind kind = DeviceIdKind::Index;
  int index = 1;     // 1-based, for Index
  std::string text;  // file, URI or serial number for the other kinds

  // "the first device", "device #3", "the device with serial number 'A00'", ... for messages.
  std::string describe() const;
};

Result<DeviceId> parseDeviceId(const std::string& device_id);

// One device as OpenNI2 enumerates it; serial is empty when it was not asked for.
struct DeviceEntry {
  std::string uri;
  std::string serial;
  std::string name;
};

// The device that `id` names among `devices`; the error names what was looked for and what
// was found. A playback file needs no list: its path is the URI to open.
Result<DeviceEntry> selectDevice(const DeviceId& id, const std::vector<DeviceEntry>& devices);

}  // namespace marvis_tracking

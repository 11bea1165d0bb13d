#include "marvis_tracking/device_id.hpp"

#include <algorithm>
#include <cctype>

namespace marvis_tracking {
namespace {

bool endsWithOni(const std::string& text) {
  if (text.size() < 4) return false;
  std::string suffix = text.substr(text.size() - 4);
  std::transform(suffix.begin(), suffix.end(), suffix.begin(), [](unsigned char c) { return std::tolower(c); });
  return suffix == ".oni";
}

bool endsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() && text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string countDevices(std::size_t n) { return std::to_string(n) + (n == 1 ? " device" : " devices") + " connected"; }

// "'a', 'b'" of the chosen field of each device, for error messages.
template <class Field>
std::string listField(const std::vector<DeviceEntry>& devices, Field field) {
  std::string list;
  for (const auto& d : devices) list += (list.empty() ? "'" : ", '") + field(d) + "'";
  return list;
}

Result<DeviceEntry> selectByIndex(const DeviceId& id, const std::vector<DeviceEntry>& devices) {
  if (static_cast<std::size_t>(id.index) > devices.size())
    return Result<DeviceEntry>::failure(id.describe() + " was asked for, but only " + countDevices(devices.size()) +
                                        " (" + listField(devices, [](const DeviceEntry& d) { return d.uri; }) + ")");
  return devices[id.index - 1];
}

Result<DeviceEntry> selectBySerial(const DeviceId& id, const std::vector<DeviceEntry>& devices) {
  for (const auto& d : devices)
    if (d.serial == id.text) return d;
  return Result<DeviceEntry>::failure("no OpenNI2 device found with serial number '" + id.text + "' (" +
                                      countDevices(devices.size()) + ", serial numbers " +
                                      listField(devices, [](const DeviceEntry& d) { return d.serial; }) + ")");
}

// An exact URI wins; otherwise a unique suffix ("@2/5" for bus 2, address 5) is accepted.
Result<DeviceEntry> selectByUri(const DeviceId& id, const std::vector<DeviceEntry>& devices) {
  for (const auto& d : devices)
    if (d.uri == id.text) return d;
  std::vector<DeviceEntry> matches;
  std::copy_if(devices.begin(), devices.end(), std::back_inserter(matches),
               [&](const DeviceEntry& d) { return endsWith(d.uri, id.text); });
  const auto uris = [](const DeviceEntry& d) { return d.uri; };
  if (matches.size() == 1) return matches.front();
  if (matches.empty())
    return Result<DeviceEntry>::failure("no OpenNI2 device found with URI '" + id.text + "' (" +
                                        countDevices(devices.size()) + ", URIs " + listField(devices, uris) + ")");
  return Result<DeviceEntry>::failure("URI '" + id.text + "' matches " + std::to_string(matches.size()) + " devices (" +
                                      listField(matches, uris) + "); give the whole URI");
}

}  // namespace

std::string DeviceId::describe() const {
  switch (kind) {
    case DeviceIdKind::Index:
      return index == 1 ? "the first device (#1)" : "device #" + std::to_string(index);
    case DeviceIdKind::PlaybackFile:
      return "the playback file '" + text + "'";
    case DeviceIdKind::Uri:
      return "the device with URI '" + text + "'";
    case DeviceIdKind::Serial:
      return "the device with serial number '" + text + "'";
  }
  return "an unknown device";
}

Result<DeviceId> parseDeviceId(const std::string& device_id) {
  DeviceId id;
  if (device_id.empty()) return id;  // first device
  if (device_id.front() == '#') {
    const std::string digits = device_id.substr(1);
    const bool all_digits = !digits.empty() && digits.size() < 6 &&
                            std::all_of(digits.begin(), digits.end(), [](unsigned char c) { return std::isdigit(c); });
    if (!all_digits || std::stoi(digits) < 1)
      return Result<DeviceId>::failure("device_id '" + device_id +
                                       "': '#' must be followed by a device number from 1, "
                                       "e.g. '#1' for the first device");
    id.index = std::stoi(digits);
    return id;
  }
  id.text = device_id;
  if (endsWithOni(device_id))
    id.kind = DeviceIdKind::PlaybackFile;
  else if (device_id.find_first_of("@/\\") != std::string::npos)
    id.kind = DeviceIdKind::Uri;
  else
    id.kind = DeviceIdKind::Serial;
  return id;
}

Result<DeviceEntry> selectDevice(const DeviceId& id, const std::vector<DeviceEntry>& devices) {
  if (id.kind == DeviceIdKind::PlaybackFile) return DeviceEntry{id.text, "", "playback file"};
  if (devices.empty())
    return Result<DeviceEntry>::failure("no OpenNI2 device found (looked for " + id.describe() +
                                        ", 0 devices connected)");
  switch (id.kind) {
    case DeviceIdKind::Index:
      return selectByIndex(id, devices);
    case DeviceIdKind::Serial:
      return selectBySerial(id, devices);
    default:
      return selectByUri(id, devices);
  }
}

}  // namespace marvis_tracking

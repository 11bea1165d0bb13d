#include "marvis_tracking/openni2_device.hpp"

#include <OpenNI.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <thread>

#include "marvis_tracking/frame_conversion.hpp"

namespace marvis_tracking {
namespace {

// OpenNI2's last error, trimmed of its tabs and newlines, for one-line messages.
std::string openniError() {
  std::string text = openni::OpenNI::getExtendedError();
  for (char& c : text)
    if (c == '\t' || c == '\n' || c == '\r') c = ' ';
  const auto first = text.find_first_not_of(' ');
  const auto last = text.find_last_not_of(' ');
  return first == std::string::npos ? "no detail from OpenNI2" : text.substr(first, last - first + 1);
}

// OpenNI2 is a process-wide library: the first user initialises it, the last shuts it down,
// so several devices (or nodelets in one manager) can coexist.
std::mutex g_openni_mutex;
int g_openni_users = 0;

std::string acquireOpenNI() {
  std::lock_guard<std::mutex> lock(g_openni_mutex);
  if (g_openni_users == 0 && openni::OpenNI::initialize() != openni::STATUS_OK)
    return "OpenNI2 failed to initialise: " + openniError();
  ++g_openni_users;
  return {};
}

void releaseOpenNI() {
  std::lock_guard<std::mutex> lock(g_openni_mutex);
  if (--g_openni_users == 0) openni::OpenNI::shutdown();
}

std::string readSerial(openni::Device& device) {
  char serial[256] = {};
  int size = sizeof(serial) - 1;
  if (device.getProperty(openni::DEVICE_PROPERTY_SERIAL_NUMBER, serial, &size) != openni::STATUS_OK) return {};
  return std::string(serial);
}

std::string describeMode(const openni::VideoMode& mode) {
  std::ostringstream out;
  out << mode.getResolutionX() << 'x' << mode.getResolutionY() << '@' << mode.getFps();
  return out.str();
}

bool sameMode(const openni::VideoMode& a, const openni::VideoMode& b) {
  return a.getResolutionX() == b.getResolutionX() && a.getResolutionY() == b.getResolutionY() &&
         a.getFps() == b.getFps() && a.getPixelFormat() == b.getPixelFormat();
}

ReadResult failedRead(std::string error) {
  ReadResult result;
  result.status = ReadStatus::Failed;
  result.error = std::move(error);
  return result;
}

StreamMode toStreamMode(const openni::VideoMode& mode) {
  return {mode.getResolutionX(), mode.getResolutionY(), mode.getFps()};
}

// The sensor's mode with this size, rate and pixel format, or an error listing what it has.
Result<openni::VideoMode> findVideoMode(const openni::VideoStream& stream, const char* what, const StreamMode& wanted,
                                        openni::PixelFormat format) {
  const auto& modes = stream.getSensorInfo().getSupportedVideoModes();
  std::string offered;
  for (int i = 0; i < modes.getSize(); ++i) {
    const openni::VideoMode& mode = modes[i];
    if (mode.getPixelFormat() != format) continue;
    if (mode.getResolutionX() == wanted.width && mode.getResolutionY() == wanted.height && mode.getFps() == wanted.fps)
      return mode;
    offered += (offered.empty() ? "" : ", ") + describeMode(mode);
  }
  std::ostringstream error;
  error << what << " mode " << wanted.width << 'x' << wanted.height << '@' << wanted.fps
        << " is not offered by this device (it offers " << (offered.empty() ? "none" : offered)
        << " in the needed pixel format)";
  return Result<openni::VideoMode>::failure(error.str());
}

PinholeCamera intrinsicsOf(const openni::VideoStream& stream, const StreamMode& mode, const char* what,
                           std::vector<std::string>& warnings) {
  auto k =
      intrinsicsFromFov(mode.width, mode.height, stream.getHorizontalFieldOfView(), stream.getVerticalFieldOfView());
  if (k) return k.value();
  warnings.push_back(std::string(what) + " stream reports no usable field of view (" + k.error() +
                     "); using the nominal Kinect intrinsics fx = fy = 525 at 640x480");
  return nominalKinectIntrinsics(mode.width, mode.height);
}

}  // namespace

struct OpenNI2Device::Impl : openni::OpenNI::DeviceDisconnectedListener {
  std::string init_error;
  openni::Device device;
  openni::VideoStream depth;
  openni::VideoStream colour;
  std::string uri;
  bool listening = false;
  std::atomic<bool> disconnected{false};
  std::chrono::steady_clock::time_point last_frame_time;
  double frame_timeout_s = 3.0;

  // Called on an OpenNI2 thread.
  void onDeviceDisconnected(const openni::DeviceInfo* info) override {
    if (info != nullptr && uri == info->getUri()) disconnected = true;
  }

  // Returns an error, empty when the stream was created.
  std::string createStream(openni::VideoStream& stream, openni::SensorType type, const char* what) {
    if (!device.hasSensor(type)) return std::string("the device has no ") + what + " sensor";
    if (stream.create(device, type) != openni::STATUS_OK)
      return std::string("cannot create the ") + what + " stream: " + openniError();
    return {};
  }

  // A live device gets the configured mode; a recording keeps its own, which is reported.
  Result<StreamMode> setMode(openni::VideoStream& stream, const char* what, const StreamMode& wanted,
                             openni::PixelFormat format, std::vector<std::string>& warnings) {
    if (device.isFile()) {
      const openni::VideoMode mode = stream.getVideoMode();
      if (mode.getPixelFormat() != format)
        return Result<StreamMode>::failure(std::string("the recording's ") + what +
                                           " stream is not in the needed pixel format");
      const StreamMode recorded = toStreamMode(mode);
      if (recorded.width != wanted.width || recorded.height != wanted.height)
        warnings.push_back(std::string("the recording's ") + what + " stream is " + describeMode(mode) +
                           ", not the configured size");
      return recorded;
    }
    auto mode = findVideoMode(stream, what, wanted, format);
    if (!mode) return Result<StreamMode>::failure(mode.error());
    // Some drivers cannot switch modes at all; the one already running needs no switch.
    if (!sameMode(stream.getVideoMode(), mode.value()) && stream.setVideoMode(mode.value()) != openni::STATUS_OK)
      return Result<StreamMode>::failure(std::string("cannot set the ") + what + " mode " + describeMode(mode.value()) +
                                         ": " + openniError());
    if (stream.getMirroringEnabled() && stream.setMirroringEnabled(false) != openni::STATUS_OK)
      warnings.push_back(std::string("cannot turn off mirroring of the ") + what + " stream");
    return wanted;
  }

  // Returns whether depth is registered to colour now.
  bool setRegistration(bool wanted, std::vector<std::string>& warnings) {
    const auto mode = wanted ? openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR : openni::IMAGE_REGISTRATION_OFF;
    if (device.getImageRegistrationMode() == mode) return wanted;
    std::string problem;
    if (!device.isImageRegistrationModeSupported(mode))
      problem = "the driver does not support it";
    else if (device.setImageRegistrationMode(mode) != openni::STATUS_OK)
      problem = openniError();
    const bool registered =
        problem.empty() ? wanted : device.getImageRegistrationMode() == openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR;
    if (!problem.empty())
      warnings.push_back(std::string("cannot turn depth-to-colour registration ") + (wanted ? "on" : "off") + " (" +
                         problem + "); depth is " + (registered ? "registered" : "unregistered"));
    return registered;
  }

  // Creates both streams and sets their modes; returns an error, empty when all went well.
  std::string prepareStreams(const CaptureConfig& config, OpenedDevice& opened) {
    std::string error = createStream(depth, openni::SENSOR_DEPTH, "depth");
    if (error.empty()) error = createStream(colour, openni::SENSOR_COLOR, "colour");
    if (!error.empty()) return error;
    auto depth_mode = setMode(depth, "depth", config.depth, openni::PIXEL_FORMAT_DEPTH_1_MM, opened.warnings);
    if (!depth_mode) return depth_mode.error();
    auto colour_mode = setMode(colour, "colour", config.colour, openni::PIXEL_FORMAT_RGB888, opened.warnings);
    if (!colour_mode) return colour_mode.error();
    opened.depth_mode = depth_mode.value();
    opened.colour_mode = colour_mode.value();
    return {};
  }

  void setSync(OpenedDevice& opened) {
    if (opened.is_playback) {
      if (device.getPlaybackControl() != nullptr) device.getPlaybackControl()->setRepeatEnabled(true);
      return;
    }
    if (device.setDepthColorSyncEnabled(true) != openni::STATUS_OK)
      opened.warnings.push_back("the device cannot synchronise depth and colour (" + openniError() +
                                "); pairs are matched by timestamp only");
  }

  Result<OpenedDevice> configureAndStart(const CaptureConfig& config, OpenedDevice opened) {
    const std::string error = prepareStreams(config, opened);
    if (!error.empty()) return Result<OpenedDevice>::failure(error);
    opened.depth_registered = setRegistration(config.depth_registration, opened.warnings);
    setSync(opened);
    if (depth.start() != openni::STATUS_OK)
      return Result<OpenedDevice>::failure("cannot start the depth stream: " + openniError());
    if (colour.start() != openni::STATUS_OK)
      return Result<OpenedDevice>::failure("cannot start the colour stream: " + openniError());
    opened.depth_intrinsics = intrinsicsOf(depth, opened.depth_mode, "depth", opened.warnings);
    opened.colour_intrinsics = intrinsicsOf(colour, opened.colour_mode, "colour", opened.warnings);
    return opened;
  }

  // A timeout is normal between frames; a long silence means the device is gone.
  ReadResult noFrameYet() const {
    const auto silence = std::chrono::steady_clock::now() - last_frame_time;
    const double silent_s = std::chrono::duration<double>(silence).count();
    if (silent_s > frame_timeout_s)
      return failedRead("no frame from device '" + uri + "' for " + std::to_string(silent_s) + " s; it seems lost");
    return ReadResult{};  // ReadStatus::Timeout
  }

  ReadResult read(openni::VideoStream& stream, StreamKind kind) {
    openni::VideoFrameRef frame;
    if (stream.readFrame(&frame) != openni::STATUS_OK || !frame.isValid())
      return failedRead("reading a frame from '" + uri + "' failed: " + openniError());
    last_frame_time = std::chrono::steady_clock::now();
    auto image = kind == StreamKind::Depth ? depthBufferToMat(frame.getData(), frame.getDataSize(), frame.getWidth(),
                                                              frame.getHeight(), frame.getStrideInBytes())
                                           : rgbBufferToMat(frame.getData(), frame.getDataSize(), frame.getWidth(),
                                                            frame.getHeight(), frame.getStrideInBytes());
    if (!image) return failedRead(image.error());
    ReadResult result;
    result.status = ReadStatus::Frame;
    result.kind = kind;
    result.frame = {frame.getTimestamp(), image.value()};
    return result;
  }

  void closeAll() {
    const bool had_streams = depth.isValid() || colour.isValid();
    for (openni::VideoStream* stream : {&depth, &colour})
      if (stream->isValid()) stream->stop();
    // Some drivers (OpenNI2's DummyDevice) end their frame thread only after its next frame;
    // destroying the stream before that frees memory the thread still uses.
    if (had_streams) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    for (openni::VideoStream* stream : {&depth, &colour})
      if (stream->isValid()) stream->destroy();
    if (listening) openni::OpenNI::removeDeviceDisconnectedListener(this);
    listening = false;
    if (device.isValid()) device.close();
    uri.clear();
    disconnected = false;
  }
};

OpenNI2Device::OpenNI2Device() : impl_(std::make_unique<Impl>()) { impl_->init_error = acquireOpenNI(); }

OpenNI2Device::~OpenNI2Device() {
  close();
  if (impl_->init_error.empty()) releaseOpenNI();
}

Result<std::vector<DeviceEntry>> OpenNI2Device::listDevices(bool read_serials) const {
  if (!impl_->init_error.empty()) return Result<std::vector<DeviceEntry>>::failure(impl_->init_error);
  openni::Array<openni::DeviceInfo> infos;
  openni::OpenNI::enumerateDevices(&infos);
  std::vector<DeviceEntry> devices;
  for (int i = 0; i < infos.getSize(); ++i) {
    DeviceEntry entry{infos[i].getUri(), "", std::string(infos[i].getVendor()) + " " + infos[i].getName()};
    openni::Device probe;
    if (read_serials && probe.open(infos[i].getUri()) == openni::STATUS_OK) {
      entry.serial = readSerial(probe);
      probe.close();
    }
    devices.push_back(entry);
  }
  return devices;
}

namespace {

// The entry to open for `id`: a recording by its path, a device from the attached ones.
Result<DeviceEntry> locateDevice(const OpenNI2Device& device, const DeviceId& id) {
  if (id.kind == DeviceIdKind::PlaybackFile) {
    if (!std::filesystem::is_regular_file(id.text))
      return Result<DeviceEntry>::failure("cannot open " + id.describe() + ": no such file");
    return selectDevice(id, {});
  }
  auto listed = device.listDevices(id.kind == DeviceIdKind::Serial);
  if (!listed) return Result<DeviceEntry>::failure(listed.error());
  return selectDevice(id, listed.value());
}

}  // namespace

Result<OpenedDevice> OpenNI2Device::open(const CaptureConfig& config) {
  close();
  if (!impl_->init_error.empty()) return Result<OpenedDevice>::failure(impl_->init_error);
  auto id = parseDeviceId(config.device_id);
  if (!id) return Result<OpenedDevice>::failure(id.error());
  auto located = locateDevice(*this, id.value());
  if (!located) return Result<OpenedDevice>::failure(located.error());

  OpenedDevice opened;
  opened.device = located.value();
  opened.is_playback = id.value().kind == DeviceIdKind::PlaybackFile;
  const std::string what = id.value().describe() + " ('" + opened.device.uri + "')";
  if (impl_->device.open(opened.device.uri.c_str()) != openni::STATUS_OK)
    return Result<OpenedDevice>::failure("cannot open " + what + ": " + openniError());
  impl_->uri = opened.device.uri;
  if (opened.device.serial.empty() && !opened.is_playback) opened.device.serial = readSerial(impl_->device);
  impl_->listening = openni::OpenNI::addDeviceDisconnectedListener(impl_.get()) == openni::STATUS_OK;

  auto started = impl_->configureAndStart(config, opened);
  if (!started) {
    close();
    return Result<OpenedDevice>::failure("cannot use " + what + ": " + started.error());
  }
  impl_->frame_timeout_s = config.frame_timeout_s;
  impl_->last_frame_time = std::chrono::steady_clock::now();
  return started;
}

void OpenNI2Device::close() { impl_->closeAll(); }

bool OpenNI2Device::isOpen() const { return impl_->device.isValid(); }

ReadResult OpenNI2Device::readFrame(int timeout_ms) {
  if (!isOpen()) return failedRead("no device is open");
  if (impl_->disconnected) return failedRead("device '" + impl_->uri + "' was disconnected");
  openni::VideoStream* streams[] = {&impl_->depth, &impl_->colour};
  int ready = -1;
  const openni::Status waited = openni::OpenNI::waitForAnyStream(streams, 2, &ready, timeout_ms);
  if (waited == openni::STATUS_TIME_OUT) return impl_->noFrameYet();
  if (waited != openni::STATUS_OK || ready < 0 || ready > 1)
    return failedRead("waiting for frames from '" + impl_->uri + "' failed: " + openniError());
  return impl_->read(*streams[ready], ready == 0 ? StreamKind::Depth : StreamKind::Colour);
}

}  // namespace marvis_tracking

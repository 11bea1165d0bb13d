// Internal: a volume (or the error that refused it) sent over a pipe, from the reader process
// (marvis_volume_reader) to readVolume. Both ends are this machine and this build, so fields
// go in native byte order: a tag byte, 'V' and the volume or 'E' and the message.
#pragma once

#include "marvis_render/volume.hpp"

#include <chrono>
#include <string>

namespace marvis_render::volume_stream {

// Write ends: false when the pipe broke (the reading side has gone).
bool writeVolume(int fd, const Volume& volume);
bool writeError(int fd, const std::string& message);

struct Received {
  enum class Kind { kVolume, kError, kIncomplete, kTimedOut } kind = Kind::kIncomplete;
  Volume volume;
  std::string error;  // kError: the reader's message
};
// Reads one message; kIncomplete when the stream ends early or is malformed, kTimedOut at the
// deadline. max_voxels bounds what the header may claim before anything is allocated.
Received read(int fd, std::chrono::steady_clock::time_point deadline, std::size_t max_voxels);

}  // namespace marvis_render::volume_stream

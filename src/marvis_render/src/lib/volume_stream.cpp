#include "volume_stream.hpp"

#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>

namespace marvis_render::volume_stream {
namespace {

constexpr std::uint32_t kMaxMessage = 1 << 20;  // an error or a description longer than this is corrupt

bool writeAll(int fd, const void* data, std::size_t size) {
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t n = ::write(fd, p, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n;
    size -= std::size_t(n);
  }
  return true;
}

template <typename T>
bool writeValue(int fd, const T& value) {
  return writeAll(fd, &value, sizeof(T));
}

bool writeText(int fd, const std::string& text) {
  const std::uint32_t size = std::uint32_t(std::min<std::size_t>(text.size(), kMaxMessage));
  return writeValue(fd, size) && writeAll(fd, text.data(), size);
}

// Reads exactly `size` bytes before the deadline.
enum class ReadResult { kOk, kEnd, kTimedOut };
ReadResult readAll(int fd, void* data, std::size_t size, std::chrono::steady_clock::time_point deadline) {
  char* p = static_cast<char*>(data);
  while (size > 0) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return ReadResult::kTimedOut;
    pollfd pfd{fd, POLLIN, 0};
    const int ready = ::poll(&pfd, 1, int(std::min<long long>(left.count(), 1000)));
    if (ready < 0 && errno != EINTR) return ReadResult::kEnd;
    if (ready <= 0) continue;
    const ssize_t n = ::read(fd, p, size);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (n <= 0) return ReadResult::kEnd;
    p += n;
    size -= std::size_t(n);
  }
  return ReadResult::kOk;
}

}  // namespace

bool writeVolume(int fd, const Volume& v) {
  bool ok = writeValue(fd, 'V');
  for (int a = 0; a < 3; ++a) ok = ok && writeValue(fd, std::int32_t(v.size[a]));
  ok = ok && writeAll(fd, v.spacing.data(), 3 * sizeof(double)) && writeAll(fd, v.origin.data(), 3 * sizeof(double)) &&
       writeAll(fd, v.direction.data(), 9 * sizeof(double)) && writeText(fd, v.description);
  return ok && writeValue(fd, std::uint64_t(v.data.size())) &&
         writeAll(fd, v.data.data(), v.data.size() * sizeof(float));
}

bool writeError(int fd, const std::string& message) { return writeValue(fd, 'E') && writeText(fd, message); }

Received read(int fd, std::chrono::steady_clock::time_point deadline, std::size_t max_voxels) {
  Received r;
  ReadResult status = ReadResult::kOk;
  const auto get = [&](void* data, std::size_t size) {
    if (status == ReadResult::kOk) status = readAll(fd, data, size, deadline);
    return status == ReadResult::kOk;
  };
  const auto getText = [&](std::string& text) {
    std::uint32_t size = 0;
    if (!get(&size, sizeof(size)) || size > kMaxMessage) return false;
    text.resize(size);
    return get(text.data(), size);
  };
  const auto finish = [&](Received::Kind kind) {
    r.kind = status == ReadResult::kTimedOut ? Received::Kind::kTimedOut : kind;
    return r;
  };
  char tag = 0;
  if (!get(&tag, 1)) return finish(Received::Kind::kIncomplete);
  if (tag == 'E') return finish(getText(r.error) ? Received::Kind::kError : Received::Kind::kIncomplete);
  if (tag != 'V') return finish(Received::Kind::kIncomplete);
  Volume& v = r.volume;
  std::int32_t size[3];
  std::uint64_t count = 0;
  if (!get(size, sizeof(size)) || !get(v.spacing.data(), 3 * sizeof(double)) ||
      !get(v.origin.data(), 3 * sizeof(double)) || !get(v.direction.data(), 9 * sizeof(double)) ||
      !getText(v.description) || !get(&count, sizeof(count)))
    return finish(Received::Kind::kIncomplete);
  v.size = Eigen::Vector3i(size[0], size[1], size[2]);
  if (v.size.minCoeff() <= 0 || count != v.voxelCount() || count > max_voxels)
    return finish(Received::Kind::kIncomplete);
  v.data.resize(count);
  if (!get(v.data.data(), count * sizeof(float))) return finish(Received::Kind::kIncomplete);
  return finish(Received::Kind::kVolume);
}

}  // namespace marvis_render::volume_stream

#include "marvis_render/volume_io.hpp"

#include "itk_reader.hpp"
#include "volume_stream.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <vector>

extern char** environ;

namespace marvis_render {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) { throw VolumeReadError(path + ": " + what); }

Volume toVolume(itk_reader::PlainVolume&& p, const std::string& path) {
  Volume v;
  for (int a = 0; a < 3; ++a) {
    v.size[a] = p.size[a];
    v.spacing[a] = p.spacing[a];
    v.origin[a] = p.origin[a];
    for (int b = 0; b < 3; ++b) v.direction(a, b) = p.direction[3 * a + b];
  }
  v.data = std::move(p.data);
  v.description = std::move(p.description);
  if (!(v.spacing.minCoeff() > 0) || !v.spacing.allFinite()) fail(path, "spacing must be positive");
  if (!v.origin.allFinite() || !v.direction.allFinite() ||
      (v.direction.transpose() * v.direction - Eigen::Matrix3d::Identity()).norm() > 1e-3)
    fail(path, "direction cosines are not orthonormal");
  for (float x : v.data)
    if (!std::isfinite(x)) fail(path, "contains NaN or infinite samples");
  return v;
}

// The file parsed here, in this process.
Volume readInProcess(const std::string& path, const VolumeReadOptions& options) {
  struct stat st {};
  if (path.empty() || ::stat(path.c_str(), &st) != 0) fail(path, "no such file or directory");
  const bool directory = S_ISDIR(st.st_mode);
  if (!directory && st.st_size == 0) fail(path, "empty file");
  if (!directory && !options.series_uid.empty())
    fail(path, "a series UID chooses among the series of a DICOM directory; this is a file");
  try {
    return toVolume(directory ? itk_reader::readDicomSeries(path, options.series_uid, options.max_voxels)
                              : itk_reader::readFile(path, options.max_voxels),
                    path);
  } catch (const itk_reader::ItkError& e) {
    throw VolumeReadError(e.what());
  } catch (const std::bad_alloc&) {
    fail(path, "out of memory while reading");
  }
}

bool executable(const std::string& file) { return !file.empty() && ::access(file.c_str(), X_OK) == 0; }

std::string describeExit(int status) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    return "crashed on it (signal " + std::to_string(sig) + ", " + ::strsignal(sig) + ")";
  }
  if (WIFEXITED(status)) return "stopped without an answer (exit status " + std::to_string(WEXITSTATUS(status)) + ")";
  return "stopped without an answer";
}

// Runs `program` on the file: it writes the volume, or the error that refused it, to fd 3.
Volume readInChild(const std::string& program, const std::string& path, const VolumeReadOptions& options) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) fail(path, std::string("cannot start the volume reader: ") + std::strerror(errno));
  std::vector<std::string> args = {program, "--fd", "3", "--max-voxels", std::to_string(options.max_voxels)};
  if (!options.series_uid.empty()) args.insert(args.end(), {"--series-uid", options.series_uid});
  args.insert(args.end(), {"--", path});
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[1], 3);  // the new fd 3 is not close-on-exec
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);  // libraries' chatter
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addclosefrom_np(&actions, 4);  // none of the node's sockets
  pid_t pid = -1;
  const int spawned = ::posix_spawn(&pid, program.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(fds[1]);
  if (spawned != 0) {
    ::close(fds[0]);
    fail(path, "cannot start the volume reader " + program + ": " + std::strerror(spawned));
  }
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::milliseconds(static_cast<long long>(std::max(0.0, options.timeout_s) * 1000));
  volume_stream::Received answer = volume_stream::read(fds[0], deadline, options.max_voxels);
  ::close(fds[0]);
  if (answer.kind == volume_stream::Received::Kind::kTimedOut) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  switch (answer.kind) {
    case volume_stream::Received::Kind::kVolume:
      return std::move(answer.volume);
    case volume_stream::Received::Kind::kError:
      throw VolumeReadError(answer.error);
    case volume_stream::Received::Kind::kTimedOut:
      fail(path, "not read within " + std::to_string(int(options.timeout_s)) +
                     " s, so the reader was stopped (a corrupt header can make ITK loop)");
    case volume_stream::Received::Kind::kIncomplete:
      break;
  }
  fail(path, "a corrupt or unsupported file: the volume reader " + describeExit(status));
}

}  // namespace

std::string volumeReaderProgram() {
  if (const char* chosen = std::getenv("MARVIS_VOLUME_READER"); chosen && *chosen) return chosen;
  for (const char* built : {MARVIS_VOLUME_READER_DEVEL, MARVIS_VOLUME_READER_INSTALL})
    if (executable(built)) return built;
  return {};
}

Volume readVolume(const std::string& path, const VolumeReadOptions& options) {
  if (!options.isolated) return readInProcess(path, options);
  const std::string program = volumeReaderProgram();
  if (program.empty()) return readInProcess(path, options);
  struct stat st {};
  if (path.empty() || ::stat(path.c_str(), &st) != 0) fail(path, "no such file or directory");
  return readInChild(program, path, options);
}

}  // namespace marvis_render

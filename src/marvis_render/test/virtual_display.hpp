// A private X display for tests that need one (VTK opens a window even to render
// off-screen). Without DISPLAY it starts its own X server (`Xvfb -displayfd`, which picks a
// free display number itself) and stops it when destroyed: no xvfb-run, no xauth, no
// re-execution of the test under a wrapper. When that fails, error() says why, naming the
// missing program or quoting the server's own message, so that a test can fail with it
// instead of leaving a "MISSING" result.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace marvis_test {

// Full path of `program` on PATH, or "" when it is not there.
inline std::string findOnPath(const std::string& program) {
  if (program.find('/') != std::string::npos) return access(program.c_str(), X_OK) == 0 ? program : "";
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    const std::string candidate = (dir.empty() ? "." : dir) + "/" + program;
    struct stat st;
    if (stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode) && access(candidate.c_str(), X_OK) == 0)
      return candidate;
  }
  return "";
}

class VirtualDisplay {
 public:
  // Uses DISPLAY when it is set; otherwise starts `server` (an Xvfb) and sets DISPLAY.
  explicit VirtualDisplay(const std::string& server = "Xvfb", double timeout_s = 15.0) {
    const char* display = std::getenv("DISPLAY");
    if (display && *display) {
      display_ = display;
      return;
    }
    start(server, timeout_s);
  }
  ~VirtualDisplay() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }
  VirtualDisplay(const VirtualDisplay&) = delete;
  VirtualDisplay& operator=(const VirtualDisplay&) = delete;

  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  const std::string& display() const { return display_; }
  bool started() const { return pid_ > 0; }

 private:
  void start(const std::string& server, double timeout_s) {
    const std::string path = findOnPath(server);
    if (path.empty()) {
      error_ = "no X display: DISPLAY is unset and the X server '" + server +
               "' is not on PATH (install Debian's package xvfb: tools/install_deps.sh)";
      return;
    }
    char log_template[] = "/tmp/marvis-xvfb-XXXXXX";
    const int log_fd = mkstemp(log_template);
    const std::string log_path = log_template;
    int fds[2];
    if (log_fd < 0 || pipe(fds) != 0) {
      error_ = "no X display: cannot create a pipe or log file for " + server;
      return;
    }
    pid_ = fork();
    if (pid_ == 0) {  // child: the X server, its output into the log
      dup2(log_fd, 1);
      dup2(log_fd, 2);
      close(fds[0]);
      const std::string fd = std::to_string(fds[1]);
      std::vector<const char*> args{path.c_str(),   "-displayfd", fd.c_str(), "-screen", "0",
                                    "1280x1024x24", "-nolisten",  "tcp",      nullptr};
      execv(path.c_str(), const_cast<char* const*>(args.data()));
      std::perror(path.c_str());
      _exit(127);
    }
    close(fds[1]);
    close(log_fd);
    std::string number;
    bool closed = false;  // the server closed its end of the pipe: it is exiting
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (number.find('\n') == std::string::npos && std::chrono::steady_clock::now() < deadline) {
      pollfd p{fds[0], POLLIN, 0};
      if (poll(&p, 1, 100) > 0) {
        char buf[32];
        const ssize_t n = read(fds[0], buf, sizeof buf);
        if (n <= 0) {
          closed = true;
          break;
        }
        number.append(buf, std::size_t(n));
      }
    }
    close(fds[0]);
    if (number.find('\n') != std::string::npos) {
      display_ = ":" + number.substr(0, number.find('\n'));
      setenv("DISPLAY", display_.c_str(), 1);
      unlink(log_path.c_str());
      return;
    }
    int status = 0;
    const bool exited = closed;
    if (!closed) kill(pid_, SIGKILL);
    waitpid(pid_, &status, 0);
    pid_ = -1;
    std::ifstream log(log_path);
    std::stringstream text;
    text << log.rdbuf();
    unlink(log_path.c_str());
    std::string message = text.str();
    if (message.size() > 600) message = "..." + message.substr(message.size() - 600);
    error_ = "no X display: " + path +
             (exited ? " exited (status " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")"
                     : " gave no display number within " + std::to_string(int(timeout_s)) + " s") +
             (message.empty() ? std::string() : ": " + message);
  }

  std::string display_, error_;
  pid_t pid_ = -1;
};

}  // namespace marvis_test

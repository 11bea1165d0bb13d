// What every MARVIS nodelet reports on /diagnostics (diagnostic_updater, once a second): its
// input and output rates, the latency of its outputs (now minus the frame's sensor stamp),
// dropped frames with the last reason, and its own state (tracking, stale lighting, ...).
// Levels a lab's monitoring can alarm on:
//   ERROR  inputs arrive but nothing has come out for `stall_s` (a stage that cannot work:
//          no camera_info, a bad volume), or the stage set ERROR itself;
//   WARN   frames dropped in the last period, an output rate below `min_output_hz` while
//          the input keeps it, a latency above `max_latency_ms`, or the stage set WARN;
//   OK     otherwise (also while no input arrives at all: an idle stage is not broken; its
//          input rate of 0 says so).
// Thread-safe: the counting calls may come from any callback thread.
#pragma once

#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>

#include <algorithm>
#include <cstdio>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>

namespace marvis_msgs {

struct StageDiagnosticsLimits {
  double min_output_hz = 0;   // 0: no rate expected (outputs on demand)
  double max_latency_ms = 0;  // 0: no latency bound
  double stall_s = 3.0;       // inputs without any output for this long: ERROR
  double silence_s = 0;       // > 0: no frame heard for this long after frames came: WARN (the
                              // camera, its cable or the network stopped)

  // A stage fed by the 30 Hz camera: below 20 Hz the overlay lags visibly.
  static StageDiagnosticsLimits videoStage(double max_latency_ms = 0) {
    StageDiagnosticsLimits l;
    l.min_output_hz = 20;
    l.max_latency_ms = max_latency_ms;
    return l;
  }
};

class StageDiagnostics {
 public:
  using Level = unsigned char;  // diagnostic_msgs::DiagnosticStatus::OK, WARN, ERROR

  StageDiagnostics(ros::NodeHandle nh, ros::NodeHandle pnh, const std::string& node_name, const std::string& task,
                   StageDiagnosticsLimits limits = {})
      : updater_(nh, pnh, absoluteName(node_name)),
        log_name_(node_name.substr(node_name.rfind('/') + 1)),
        limits_(limits) {
    updater_.setHardwareID("none");  // a software stage (the capture nodelet sets its device)
    updater_.add(task, this, &StageDiagnostics::report);
    timer_ =
        nh.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) { updater_.force_update(); });
    last_output_ = last_input_ = ros::WallTime::now();
  }

  void setHardwareId(const std::string& id) { updater_.setHardwareID(id); }
  void setLimits(const StageDiagnosticsLimits& limits) {
    std::lock_guard<std::mutex> lock(mutex_);
    limits_ = limits;
  }

  void input() {
    std::lock_guard<std::mutex> lock(mutex_);
    ++inputs_;
    last_input_ = ros::WallTime::now();
  }
  // A frame arrived (for silence_s; input() counts the frames the stage works on).
  void heard() {
    std::lock_guard<std::mutex> lock(mutex_);
    last_heard_ = ros::WallTime::now();
    if (silence_logged_) ROS_INFO("%s: frames arrive again", log_name_.c_str());
    silence_logged_ = false;
  }
  // One output of the frame captured at `stamp` (a zero stamp: no latency).
  void output(const ros::Time& stamp) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++outputs_;
    last_output_ = ros::WallTime::now();
    if (!stamp.isZero()) {
      const double ms = (ros::Time::now() - stamp).toSec() * 1e3;
      latency_max_ms_ = std::max(latency_max_ms_, ms);
      latency_sum_ms_ += ms;
      ++latency_count_;
    }
  }
  // A frame dropped because of `why`. Returns whether to log it now: a new reason at once, the
  // same one at most every `log_period_s` (a throttle per reason, not per call site, so
  // that one reason does not hide another).
  bool dropped(const std::string& why, double log_period_s = 5.0, std::size_t count = 1) {
    std::lock_guard<std::mutex> lock(mutex_);
    dropped_ += count, dropped_total_ += count;
    last_drop_ = why;
    return dueToLog(why, log_period_s);
  }
  // A frame dropped because of `why`: counted, and logged as "<node>: <why>; frame dropped"
  // (a new reason at once, the same one at most every 5 s): an error, or a warning for what
  // the stream's timing caused (a frame without its partner, a stale stamp), not the stage.
  void dropFrame(const std::string& why, bool error = true) {
    if (!dropped(why)) return;
    if (error)
      ROS_ERROR("%s: %s; frame dropped", log_name_.c_str(), why.c_str());
    else
      ROS_WARN("%s: %s; frame dropped", log_name_.c_str(), why.c_str());
  }
  // `count` older frames skipped for the newest one because `work` (e.g. "rendering") is
  // slower than the camera: counted as drops, and a warning at most every 5 s.
  void superseded(std::size_t count, const std::string& work) {
    if (count > 0 && dropped("superseded by a newer frame (" + work + " slower than the camera)", 5.0, count))
      ROS_WARN("%s: %s is slower than the camera: the newest frame is worked on, older ones are skipped",
               log_name_.c_str(), work.c_str());
  }
  // A fault in the input that the stage worked around (frames missing upstream, invalid pixels
  // ignored): counted apart from its own drops, a WARN for the period, logged as dropFrame's
  // reasons are.
  void inputProblem(const std::string& why) {
    bool log = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++input_problems_, ++input_problems_total_;
      last_input_problem_ = why;
      log = dueToLog(why, 5.0);
    }
    if (log) ROS_WARN("%s: %s", log_name_.c_str(), why.c_str());
  }
  // The stage's own state, reported until changed (e.g. "tracking", WARN "lost").
  void setState(Level level, const std::string& message) {
    std::lock_guard<std::mutex> lock(mutex_);
    state_level_ = level;
    state_ = message;
  }
  // A value shown beside the counts (e.g. frames fused); kept until set again.
  void setValue(const std::string& key, const std::string& value) {
    std::lock_guard<std::mutex> lock(mutex_);
    values_[key] = value;
  }

  static std::string fixed(double v, int decimals = 1) {
    char text[40];
    std::snprintf(text, sizeof text, "%.*f", decimals, v);
    return text;
  }

 private:
  // Under mutex_: whether `why` is new or was last logged `period_s` ago (then noted as logged
  // now): one throttle per reason, so that one reason does not hide another.
  bool dueToLog(const std::string& why, double period_s) {
    const ros::WallTime now = ros::WallTime::now();
    if (logged_.size() > 64) logged_.clear();  // bounded: reasons with changing numbers in them
    auto [it, fresh] = logged_.emplace(why, now);
    if (!fresh && (now - it->second).toSec() < period_s) return false;
    it->second = now;
    return true;
  }

  // diagnostic_updater drops the first character of the name it is given (the leading '/' of a
  // node's name); a nodelet loaded by the manager's load_nodelet service may have none.
  static std::string absoluteName(const std::string& name) {
    return !name.empty() && name[0] == '/' ? name : "/" + name;
  }

  void report(diagnostic_updater::DiagnosticStatusWrapper& status) {
    using diagnostic_msgs::DiagnosticStatus;
    std::lock_guard<std::mutex> lock(mutex_);
    const ros::WallTime now = ros::WallTime::now();
    const double period = std::max(1e-3, (now - last_report_).toSec());
    const bool first = last_report_.isZero();
    last_report_ = now;
    const double in_hz = first ? 0 : inputs_ / period, out_hz = first ? 0 : outputs_ / period;
    const double idle_s = (now - last_output_).toSec();
    const bool fed = (now - last_input_).toSec() < 2.0 && inputs_ > 0;

    Level level = DiagnosticStatus::OK;
    std::string message = state_.empty() ? "running" : state_;
    // The worst level's reasons, all of them: a period with a dropped frame and an input
    // problem says both, so that neither hides the other from a monitor.
    auto raise = [&](Level l, const std::string& why) {
      if (l > level)
        level = l, message = why;
      else if (l == level && l > DiagnosticStatus::OK && !why.empty())
        message += "; " + why;
    };
    raise(state_level_, state_);
    // The most telling warning first: a dropped frame's reason, then a rate this stage (not its
    // input) fails to keep.
    if (dropped_ > 0) raise(DiagnosticStatus::WARN, std::to_string(dropped_) + " frames dropped: " + last_drop_);
    if (input_problems_ > 0)
      raise(DiagnosticStatus::WARN, std::to_string(input_problems_) + " input problems: " + last_input_problem_);
    if (!first && fed && limits_.min_output_hz > 0 && in_hz >= limits_.min_output_hz && out_hz < limits_.min_output_hz)
      raise(DiagnosticStatus::WARN, "output at " + fixed(out_hz) + " Hz, below " + fixed(limits_.min_output_hz) +
                                        " while input arrives at " + fixed(in_hz));
    const double latency_mean = latency_count_ ? latency_sum_ms_ / latency_count_ : 0;
    if (limits_.max_latency_ms > 0 && latency_count_ && latency_mean > limits_.max_latency_ms)
      raise(DiagnosticStatus::WARN, "latency " + fixed(latency_mean) + " ms, above " + fixed(limits_.max_latency_ms));
    const double silent_s = last_heard_.isZero() ? 0 : (now - last_heard_).toSec();
    if (limits_.silence_s > 0 && silent_s > limits_.silence_s) {
      const std::string why = "no frame for " + fixed(silent_s) + " s (the camera, its cable or the network stopped?)";
      raise(DiagnosticStatus::WARN, why);
      if (!silence_logged_) ROS_WARN("%s: %s", log_name_.c_str(), why.c_str());
      silence_logged_ = true;
    }
    if (fed && idle_s > limits_.stall_s)
      raise(DiagnosticStatus::ERROR, "no output for " + fixed(idle_s) + " s while input arrives" +
                                         (last_drop_.empty() ? std::string() : ": " + last_drop_));
    status.summary(level, message);
    status.add("input rate (Hz)", fixed(in_hz));
    status.add("output rate (Hz)", fixed(out_hz));
    status.add("latency mean (ms)", fixed(latency_mean));
    status.add("latency max (ms)", fixed(latency_max_ms_));
    status.add("dropped this period", dropped_);
    status.add("dropped in all", dropped_total_);
    status.add("last drop", last_drop_.empty() ? std::string("none") : last_drop_);
    if (input_problems_total_ > 0) {
      status.add("input problems this period", input_problems_);
      status.add("input problems in all", input_problems_total_);
      status.add("last input problem", last_input_problem_);
    }
    for (const auto& [key, value] : values_) status.add(key, value);
    inputs_ = outputs_ = dropped_ = input_problems_ = 0;
    latency_max_ms_ = latency_sum_ms_ = 0;
    latency_count_ = 0;
  }

  diagnostic_updater::Updater updater_;
  std::string log_name_;  // the node's name without its namespace, as the logs name it
  ros::WallTimer timer_;
  std::mutex mutex_;
  StageDiagnosticsLimits limits_;
  uint64_t inputs_ = 0, outputs_ = 0, dropped_ = 0, dropped_total_ = 0, latency_count_ = 0;
  uint64_t input_problems_ = 0, input_problems_total_ = 0;
  double latency_max_ms_ = 0, latency_sum_ms_ = 0;
  ros::WallTime last_input_, last_output_, last_report_, last_heard_;
  bool silence_logged_ = false;
  std::string last_drop_, last_input_problem_, state_;
  Level state_level_ = diagnostic_msgs::DiagnosticStatus::OK;
  std::map<std::string, std::string> values_;
  std::map<std::string, ros::WallTime> logged_;  // when each drop reason was last logged
};

}  // namespace marvis_msgs

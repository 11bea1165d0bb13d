// A nodelet's private parameters, read and checked when it starts. Every problem is gathered
// (a value of the wrong type, which roscpp's param() would silently replace by the default; a
// value out of range; a missing required one; a library config's own validate()), so that a
// launch file's mistakes give one error that lists them all, as CaptureConfig::validate does
// for the capture. A nodelet with problems logs them once (FATAL), reports ERROR on
// /diagnostics and does no work.
#pragma once

#include <ros/ros.h>

#include <cmath>
#include <cstdlib>
#include <initializer_list>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "marvis_msgs/stage_diagnostics.h"

namespace marvis_msgs {

class NodeParams {
 public:
  explicit NodeParams(const ros::NodeHandle& pnh) : pnh_(pnh) {}

  // ~name into `value`, `fallback` when it is not set (as ros::NodeHandle::param).
  template <class T, class D>
  void read(const std::string& name, T& value, const D& fallback) {
    value = fallback;
    if (!pnh_.hasParam(name)) return;
    if (pnh_.getParam(name, value)) return;
    value = fallback;
    if constexpr (std::is_floating_point_v<T>) {
      // A launch file's value="nan" (or "inf", "1e-3" given as text) arrives as a string.
      std::string text;
      if (pnh_.getParam(name, text)) {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (!text.empty() && end && *end == '\0') return void(value = T(v));
      }
    }
    problem("~" + name + " must be " + typeName(value) + ", not " + shown(name));
  }
  template <class T>
  T get(const std::string& name, const T& fallback) {
    T value;
    read(name, value, fallback);
    return value;
  }
  std::string get(const std::string& name, const char* fallback) { return get(name, std::string(fallback)); }

  // Checks; each sentence names the parameter and the value it had.
  void positive(const std::string& name, double value) {
    if (!(value > 0)) problem("~" + name + " must be positive, not " + number(value));
  }
  void atLeast(const std::string& name, double value, double min) {
    if (!(value >= min)) problem("~" + name + " must be at least " + number(min) + ", not " + number(value));
  }
  void finiteOrNan(const std::string& name, double value) {
    if (std::isinf(value)) problem("~" + name + " must be finite (or NaN for its default), not " + number(value));
  }
  void notEmpty(const std::string& name, const std::string& value) {
    if (value.empty()) problem("~" + name + " is required");
  }
  void oneOf(const std::string& name, const std::string& value, std::initializer_list<const char*> allowed) {
    std::string list;
    for (const char* a : allowed) {
      if (value == a) return;
      list += (list.empty() ? "" : ", ") + std::string(a);
    }
    problem("~" + name + " must be one of " + list + ", not '" + value + "'");
  }
  void require(bool ok, const std::string& sentence) {
    if (!ok) problem(sentence);
  }
  void add(const std::vector<std::string>& sentences) {
    for (const std::string& s : sentences) problem(s);
  }
  // A check that throws std::exception (a library's set-up or parser): its message is a problem.
  template <class F>
  void check(F&& f) {
    try {
      f();
    } catch (const std::exception& e) {
      problem(e.what());
    }
  }
  // The same, its message prefixed by what was checked (e.g. "~anterior").
  template <class F>
  void check(const std::string& what, F&& f) {
    try {
      f();
    } catch (const std::exception& e) {
      problem(what + ": " + e.what());
    }
  }
  void problem(const std::string& sentence) { problems_.push_back(sentence); }

  bool ok() const { return problems_.empty(); }
  const std::vector<std::string>& problems() const { return problems_; }
  std::string joined() const {
    std::string all;
    for (const std::string& p : problems_) all += (all.empty() ? "" : "; ") + p;
    return all;
  }

  // With problems: one FATAL line "<node>: invalid parameters, not running: ...", ERROR on
  // /diagnostics, and false. The caller then returns from onInit. `node_name` is the
  // nodelet's getName(); the line names it without its namespace, as the other logs do.
  bool accept(const std::string& node_name, StageDiagnostics* diagnostics) const {
    if (ok()) return true;
    const std::string node = node_name.substr(node_name.rfind('/') + 1);
    ROS_FATAL("%s: invalid parameters, not running: %s", node.c_str(), joined().c_str());
    if (diagnostics) diagnostics->setState(diagnostic_msgs::DiagnosticStatus::ERROR, "invalid parameters: " + joined());
    return false;
  }

  static std::string number(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  }

 private:
  static const char* typeName(const std::string&) { return "a string"; }
  static const char* typeName(bool) { return "true or false"; }
  static const char* typeName(int) { return "an integer"; }
  static const char* typeName(double) { return "a number"; }
  static const char* typeName(float) { return "a number"; }
  template <class T>
  static const char* typeName(const std::vector<T>&) {
    return "a list";
  }
  template <class T>
  static const char* typeName(const T&) {
    return "of another type";
  }

  // The value as the launch file gave it, for the message.
  std::string shown(const std::string& name) const {
    XmlRpc::XmlRpcValue v;
    if (!pnh_.getParam(name, v)) return "unreadable";
    switch (v.getType()) {
      case XmlRpc::XmlRpcValue::TypeString:
        return "'" + static_cast<std::string>(v) + "'";
      case XmlRpc::XmlRpcValue::TypeInt:
        return std::to_string(static_cast<int>(v));
      case XmlRpc::XmlRpcValue::TypeDouble:
        return number(static_cast<double>(v));
      case XmlRpc::XmlRpcValue::TypeBoolean:
        return static_cast<bool>(v) ? "true" : "false";
      case XmlRpc::XmlRpcValue::TypeArray:
        return "a list";
      case XmlRpc::XmlRpcValue::TypeStruct:
        return "a dictionary";
      default:
        return "a value of another type";
    }
  }

  ros::NodeHandle pnh_;
  std::vector<std::string> problems_;
};

}  // namespace marvis_msgs

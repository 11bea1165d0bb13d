// A value, or a human-readable sentence saying why there is none. Used where failing is an
// expected outcome (no device attached, a bad parameter) that the caller must report.
#pragma once

#include <optional>
#include <string>
#include <utility>

namespace marvis_tracking {

template <class T>
class Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // implicit, so that `return value;` works

  static Result failure(std::string error) {
    Result result;
    result.error_ = std::move(error);
    return result;
  }

  bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }
  // Throws std::bad_optional_access on a failure: check ok() first.
  const T& value() const { return value_.value(); }
  T& value() { return value_.value(); }
  const std::string& error() const { return error_; }

 private:
  Result() = default;
  std::optional<T> value_;
  std::string error_;
};

}  // namespace marvis_tracking

// The one exception hierarchy of binpick. Exceptions are for setup and for "cannot do this";
// cyclic paths (the robot link, acquisition loops) return status values instead.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace binpick {

/// Root of every exception binpick throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A configuration file or value is wrong. The message names file, line, key and value; when
/// a file has several mistakes, Problems() lists each (one "file:line: key: what" per entry) and
/// what() joins them with newlines.
class ConfigError : public Error {
 public:
  explicit ConfigError(const std::string& problem) : Error(problem), problems_{problem} {}
  explicit ConfigError(std::vector<std::string> problems)
      : Error(Join(problems)), problems_(std::move(problems)) {}
  const std::vector<std::string>& Problems() const { return problems_; }

 private:
  static std::string Join(const std::vector<std::string>& lines) {
    std::string text;
    for (const auto& line : lines) text += (text.empty() ? "" : "\n") + line;
    return text;
  }
  std::vector<std::string> problems_;
};

/// A device operation was called in a lifecycle state that does not allow it.
class LifecycleError : public Error {
 public:
  using Error::Error;
};

/// A device failed: lost connection, refused a setting, reported a fault.
class DeviceError : public Error {
 public:
  using Error::Error;
};

/// A device did not answer in time.
class TimeoutError : public DeviceError {
 public:
  using DeviceError::DeviceError;
};

/// A pose was requested where none was recorded (outside the span of a pose history, or across
/// a gap in it).
class PoseHistoryError : public Error {
 public:
  using Error::Error;
};

}  // namespace binpick

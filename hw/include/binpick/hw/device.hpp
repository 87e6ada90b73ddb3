// The lifecycle every device behind the hardware interfaces follows.
//
//            Configure()            Activate()
//   kUnconfigured ───────▶ kInactive ───────▶ kActive
//         ▲      ◀─────── │       ◀───────
//         │      Cleanup()          Deactivate()
//
// - Configure: read settings, open connections, check the device is the one configured
//   (a camera's serial, the robot controller's address). No motion, no acquisition.
// - Activate: the device may act (the robot moves, the camera and scanner acquire).
// - Deactivate: stop acting, keep connections (the robot holds still).
// - Cleanup: close connections, free resources; Configure may follow again.
// A transition that throws leaves the state unchanged. Calling an operation in a state that does
// not allow it throws LifecycleError naming the device, the operation and the state.
// Implementations call ShutdownNoThrow() from their destructor: it deactivates and cleans up
// from whatever state the device is in, logging (not throwing) errors, and cleans up even when
// deactivation failed, so that sockets and streams are not leaked.
//
// Threading: lifecycle transitions are called from one thread (the composition root or the cell
// controller); State() may be read from any thread. Implementations document which of their
// other calls are thread-safe.
#pragma once

#include <atomic>
#include <string>
#include <string_view>

namespace binpick::hw {

enum class LifecycleState { kUnconfigured, kInactive, kActive };

std::string_view ToString(LifecycleState state);

class Device {
 public:
  explicit Device(std::string name) : name_(std::move(name)) {}
  /// Logs an error when the implementation did not shut the device down (see ShutdownNoThrow).
  virtual ~Device();
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  void Configure();
  void Activate();
  void Deactivate();
  void Cleanup();

  LifecycleState State() const { return state_.load(); }
  bool IsActive() const { return State() == LifecycleState::kActive; }
  /// The device's name in the cell configuration ("robot", "camera", "scanner").
  const std::string& Name() const { return name_; }

 protected:
  virtual void OnConfigure() = 0;
  virtual void OnActivate() = 0;
  virtual void OnDeactivate() = 0;
  virtual void OnCleanup() = 0;

  /// Throws LifecycleError unless the device is active; `operation` names the call.
  void RequireActive(std::string_view operation) const;
  /// Implementations call this from their destructor: it deactivates and cleans up whatever
  /// state the device is in, logging (not throwing) errors; when deactivation fails it still
  /// cleans up. It cannot live in ~Device because the derived part is gone by then.
  void ShutdownNoThrow() noexcept;

 private:
  void Transition(LifecycleState from, LifecycleState to, std::string_view name,
                  void (Device::*step)());

  std::string name_;
  std::atomic<LifecycleState> state_{LifecycleState::kUnconfigured};
};

}  // namespace binpick::hw

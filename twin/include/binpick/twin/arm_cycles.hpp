// The arm's interpolation cycles, as the twin's sensors see them: after every 12 ms cycle the
// arm's driver (the simulated robot, or the virtual KUKA controller's arm) publishes the state it
// reached, and the observers (the scanner) sample the world there.
#pragma once

#include <functional>
#include <mutex>
#include <utility>
#include <vector>

#include <binpick/hw/robot.hpp>

namespace binpick::twin {

class ArmCycles {
 public:
  using Observer = std::function<void(const hw::RobotState&)>;

  /// Adds a function called after every interpolation cycle with the state just published, in
  /// the order added, on the thread that drives the arm and with the world's lock held when the
  /// world is shared (CellWorld::Mutex): an observer uses the world directly and must not take
  /// that lock again (no camera grab in an observer). Thread-safe. Returns a handle for
  /// RemoveCycleObserver().
  int AddCycleObserver(Observer observer) {
    std::lock_guard lock(observers_mutex_);
    observers_.emplace_back(next_observer_, std::move(observer));
    return next_observer_++;
  }
  /// Removes an observer (one whose owner goes away before the arm); when it returns, the
  /// observer is not running and will not run again. Thread-safe; not from an observer.
  void RemoveCycleObserver(int handle) {
    std::lock_guard lock(observers_mutex_);
    std::erase_if(observers_, [handle](const auto& o) { return o.first == handle; });
  }

 protected:
  ~ArmCycles() = default;
  void NotifyCycle(const hw::RobotState& state) const {
    std::lock_guard lock(observers_mutex_);
    for (const auto& [handle, observer] : observers_) observer(state);
  }

 private:
  mutable std::mutex observers_mutex_;  // observers_: added and removed while the arm runs
  std::vector<std::pair<int, Observer>> observers_;
  int next_observer_ = 0;
};

}  // namespace binpick::twin

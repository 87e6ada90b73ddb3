// The arm's interpolation cycles, as the twin's sensors see them: after every 12 ms cycle the
// arm's driver (the simulated robot, or the virtual KUKA controller's arm) publishes the state it
// reached, and the observers (the scanner) sample the world there.
#pragma once

#include <functional>
#include <utility>
#include <vector>

#include <binpick/hw/robot.hpp>

namespace binpick::twin {

class ArmCycles {
 public:
  using Observer = std::function<void(const hw::RobotState&)>;

  /// Adds a function called after every interpolation cycle with the state just published, in
  /// the order added, on the thread that drives the arm and with the world's lock held when the
  /// world is shared (CellWorld::Mutex). Add before the arm runs. Returns a handle for
  /// RemoveCycleObserver().
  int AddCycleObserver(Observer observer) {
    observers_.emplace_back(next_observer_, std::move(observer));
    return next_observer_++;
  }
  /// Removes an observer (one whose owner goes away before the arm). Not while the arm runs.
  void RemoveCycleObserver(int handle) {
    std::erase_if(observers_, [handle](const auto& o) { return o.first == handle; });
  }

 protected:
  ~ArmCycles() = default;
  void NotifyCycle(const hw::RobotState& state) const {
    for (const auto& [handle, observer] : observers_) observer(state);
  }

 private:
  std::vector<std::pair<int, Observer>> observers_;
  int next_observer_ = 0;
};

}  // namespace binpick::twin

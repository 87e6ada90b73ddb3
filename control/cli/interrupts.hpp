// Ctrl-C and SIGTERM for the commands that run a cell: the first asks the run to stop (the robot
// holds still); the handler then steps aside, so that a second one ends a run that does not stop.
#pragma once

#include <atomic>
#include <cstdio>
#include <functional>
#include <thread>

namespace binpick::control::internal {

/// While it lives, SIGINT and SIGTERM call `on_interrupt` (on a watcher thread, not in the
/// handler); the handlers before it are restored at the end.
class InterruptGuard {
 public:
  explicit InterruptGuard(std::function<void()> on_interrupt);
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;
  /// A signal came since the guard was made.
  bool Interrupted() const { return interrupted_; }

 private:
  std::atomic<bool> done_{false};
  std::atomic<bool> interrupted_{false};
  std::thread watcher_;
  void (*old_int_)(int) = nullptr;
  void (*old_term_)(int) = nullptr;
};

/// Where every command says who stopped the run on a signal.
inline constexpr const char* kSignalSource = "Ctrl-C or SIGTERM (the terminal)";

/// A guard that asks `stop(kSignalSource)` on the first signal, saying so on stderr as `command`
/// ("binpick clear").
template <typename Stoppable>
InterruptGuard StopOnInterrupt(Stoppable& target, const char* command) {
  return InterruptGuard([&target, command] {
    std::fprintf(stderr, "%s: interrupted: stopping the robot (once more to end at once)\n",
                 command);
    target.RequestStop(kSignalSource);
  });
}

}  // namespace binpick::control::internal

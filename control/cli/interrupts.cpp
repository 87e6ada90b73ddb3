#include "interrupts.hpp"

#include <chrono>
#include <csignal>

namespace binpick::control::internal {

namespace {

std::atomic<bool> g_interrupted{false};
// signal() is async-signal-safe; so is a lock-free atomic store.
extern "C" void OnInterrupt(int signal_number) {
  g_interrupted = true;
  std::signal(signal_number, SIG_DFL);
}

}  // namespace

InterruptGuard::InterruptGuard(std::function<void()> on_interrupt) {
  g_interrupted = false;
  old_int_ = std::signal(SIGINT, OnInterrupt);
  old_term_ = std::signal(SIGTERM, OnInterrupt);
  watcher_ = std::thread([this, on_interrupt = std::move(on_interrupt)] {
    while (!done_) {
      if (g_interrupted.exchange(false)) {
        interrupted_ = true;
        if (on_interrupt) on_interrupt();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
}

InterruptGuard::~InterruptGuard() {
  done_ = true;
  watcher_.join();
  std::signal(SIGINT, old_int_ == SIG_ERR ? SIG_DFL : old_int_);
  std::signal(SIGTERM, old_term_ == SIG_ERR ? SIG_DFL : old_term_);
}

}  // namespace binpick::control::internal

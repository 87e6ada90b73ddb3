#include <spdlog/spdlog.h>

#include <binpick/hw/device.hpp>
#include <binpick/hw/errors.hpp>

namespace binpick::hw {

std::string_view ToString(LifecycleState state) {
  switch (state) {
    case LifecycleState::kUnconfigured:
      return "unconfigured";
    case LifecycleState::kInactive:
      return "inactive";
    case LifecycleState::kActive:
      return "active";
  }
  return "?";
}

void Device::Transition(LifecycleState from, LifecycleState to, std::string_view name,
                        void (Device::*step)()) {
  if (state_ != from) {
    throw LifecycleError(name_ + ": cannot " + std::string(name) + " while " +
                         std::string(ToString(state_)) + " (needs " + std::string(ToString(from)) +
                         ")");
  }
  (this->*step)();  // throws: state unchanged
  state_ = to;
  spdlog::debug("{}: {} -> {}", name_, ToString(from), ToString(to));
}

void Device::Configure() {
  Transition(LifecycleState::kUnconfigured, LifecycleState::kInactive, "configure",
             &Device::OnConfigure);
}
void Device::Activate() {
  Transition(LifecycleState::kInactive, LifecycleState::kActive, "activate", &Device::OnActivate);
}
void Device::Deactivate() {
  Transition(LifecycleState::kActive, LifecycleState::kInactive, "deactivate",
             &Device::OnDeactivate);
}
void Device::Cleanup() {
  Transition(LifecycleState::kInactive, LifecycleState::kUnconfigured, "clean up",
             &Device::OnCleanup);
}

void Device::RequireActive(std::string_view operation) const {
  if (state_ != LifecycleState::kActive) {
    throw LifecycleError(name_ + ": " + std::string(operation) +
                         " needs the device active, it is " + std::string(ToString(state_)));
  }
}

void Device::ShutdownNoThrow() noexcept {
  try {
    if (state_ == LifecycleState::kActive) Deactivate();
    if (state_ == LifecycleState::kInactive) Cleanup();
  } catch (const std::exception& e) {
    spdlog::error("{}: shutdown failed: {}", name_, e.what());
  }
}

}  // namespace binpick::hw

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

Device::~Device() {
  if (State() != LifecycleState::kUnconfigured) {
    spdlog::error("{}: destroyed while {}: its implementation does not call ShutdownNoThrow()",
                  name_, ToString(State()));
  }
}

void Device::Transition(LifecycleState from, LifecycleState to, std::string_view name,
                        void (Device::*step)()) {
  if (State() != from) {
    throw LifecycleError(name_ + ": cannot " + std::string(name) + " while " +
                         std::string(ToString(State())) + " (needs " + std::string(ToString(from)) +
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
  if (State() != LifecycleState::kActive) {
    throw LifecycleError(name_ + ": " + std::string(operation) +
                         " needs the device active, it is " + std::string(ToString(State())));
  }
}

void Device::ShutdownNoThrow() noexcept {
  if (State() == LifecycleState::kActive) {
    try {
      Deactivate();
    } catch (const std::exception& e) {
      spdlog::error("{}: deactivating on shutdown failed: {}; cleaning up anyway", name_, e.what());
      state_ = LifecycleState::kInactive;
    }
  }
  if (State() == LifecycleState::kInactive) {
    try {
      Cleanup();
    } catch (const std::exception& e) {
      spdlog::error("{}: cleaning up on shutdown failed: {}", name_, e.what());
    }
    state_ = LifecycleState::kUnconfigured;  // nothing more can be done for it
  }
}

}  // namespace binpick::hw

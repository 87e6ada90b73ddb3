#include <binpick/hw/errors.hpp>
#include <binpick/twin/controller_arm.hpp>

namespace binpick::twin {

ControllerArm::ControllerArm(const hw::CellConfig& config, CellWorld& world,
                             std::shared_ptr<SimClock> clock, double cycle_s)
    : world_(world),
      clock_(std::move(clock)),
      kinematics_(config.calibration.X_FlangeTcp),
      cycle_s_(cycle_s) {
  if (!clock_) throw Error("controller arm: no clock");
  std::lock_guard lock(world_.Mutex());
  clock_->Set(world_.Time());
}

void ControllerArm::Couple(VirtualControllerOptions& options) {
  options.cycle_s = cycle_s_;
  {
    std::lock_guard lock(world_.Mutex());
    options.start_joints = world_.ArmJoints();
  }
  options.on_cycle = [this](const hw::Joints& q, bool suction) { return Cycle(q, suction); };
}

ArmFeedback ControllerArm::Cycle(const hw::Joints& q, bool suction) {
  ArmFeedback feedback;
  std::lock_guard lock(world_.Mutex());
  const bool supplied = suction && world_.Time() >= vacuum_failed_until_s_;
  if (supplied != world_.SuctionOn()) world_.SetSuction(supplied);
  world_.MoveArm(q, cycle_s_);
  clock_->Set(world_.Time());
  hw::RobotState state;
  state.stamp = clock_->Now();
  state.joints = world_.ArmJoints();
  state.X_BaseTcp = kinematics_.Forward(state.joints);
  state.vacuum = world_.Vacuum();
  NotifyCycle(state);
  feedback.vacuum = state.vacuum;
  if (const std::string touched = TakeCollisions(world_, collisions_, mutex_); !touched.empty())
    feedback.stop = "collision detection: " + touched + "; the arm stopped";
  world_.TakeSuctionEvents();  // the program watches the vacuum switch, not the events
  return feedback;
}

std::vector<Collision> ControllerArm::Collisions() const {
  std::lock_guard lock(mutex_);
  return collisions_;
}

}  // namespace binpick::twin

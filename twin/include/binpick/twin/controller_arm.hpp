// The virtual KUKA controller's arm in a CellWorld: what couples the virtual controller (which
// runs the KRL program and speaks RSI) to the twin's physics. Every interpolation cycle, on the
// controller's thread and under the world's lock, it switches the suction as $OUT says, moves the
// world's arm to the joints the interpolator reached (the physics advancing underneath), sets the
// simulated clock to the world's time, lets the cycle's observers (the scanner) sample the world,
// and answers the vacuum switch. A touch of the fixed cell stops the arm and the program, as the
// KRC's collision detection does.
#pragma once

#include <memory>
#include <mutex>
#include <vector>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/twin/arm_cycles.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_robot.hpp>
#include <binpick/twin/virtual_controller.hpp>

namespace binpick::twin {

class ControllerArm final : public ArmCycles {
 public:
  /// The world and the clock must outlive the arm; `cycle_s` is the controller's cycle.
  ControllerArm(const hw::CellConfig& config, CellWorld& world, std::shared_ptr<SimClock> clock,
                double cycle_s = 0.012);

  /// The virtual controller's on_cycle.
  ArmFeedback Cycle(const hw::Joints& q, bool suction);
  /// Options for a virtual controller that drives this arm: the cycle, the start joints (where
  /// the world's arm stands) and on_cycle.
  void Couple(VirtualControllerOptions& options);

  /// The vacuum supply fails for `seconds` of simulated time from the next cycle (a hose that
  /// comes off): the cup holds nothing whatever $OUT says, and a pellet on it falls. For the
  /// tests of what the cell does then; call it from a cycle observer or before the arm runs.
  void FailVacuum(double seconds) { vacuum_failed_until_s_ = world_.Time() + seconds; }

  /// Every collision so far, oldest first (the fixed cell's, which stopped the arm, and the tool
  /// brushing pellets). Thread-safe.
  std::vector<Collision> Collisions() const;

 private:
  CellWorld& world_;
  std::shared_ptr<SimClock> clock_;
  hw::Kr5Kinematics kinematics_;
  double cycle_s_;
  double vacuum_failed_until_s_ = -1.0;  // on the arm's thread
  mutable std::mutex mutex_;             // collisions_
  std::vector<Collision> collisions_;
};

}  // namespace binpick::twin

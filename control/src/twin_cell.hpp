// The twin's half of the composition root (cell_factory.hpp): the twin's devices on a world,
// and the cell made of them: a settled pile in a CellWorld, the robot, the simulated
// scanner and camera, all active. The world's tube stands where the twin puts it - off its
// nominal position by a seeded offset within the configured uncertainty, as a real tube is - and
// the controller gets only the nominal configuration. Private to control/; twin builds only.
//
// The robot is one of two:
// - the simulated robot (`--robot twin`): hw::Robot on the world directly, one thread;
// - the KUKA twin (`--robot kuka-twin`): the real driver (hw::KukaRobot) listening on loopback,
//   the virtual controller running krl/'s program and connecting to it over RSI, its arm driving
//   the world (ControllerArm) on the controller's thread. The world is then shared: its users
//   lock CellWorld::Mutex.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <ostream>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/cell_config.hpp>
#include <binpick/krl/krl.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_camera.hpp>
#include <binpick/twin/sim_robot.hpp>
#include <binpick/twin/sim_scanner.hpp>

#include "cell_factory.hpp"
#include "twin_output.hpp"

namespace binpick::hw {
class KukaRobot;
}
namespace binpick::twin {
class ControllerArm;
class VirtualController;
}  // namespace binpick::twin

namespace binpick::control::internal {

enum class TwinRobot { kSimulated, kKukaTwin };

struct TwinCellOptions {
  PileArgs pile;
  /// The real tube's offset from the nominal (x, y in the base, m); none: seeded, within 70 % of
  /// the configured uncertainty.
  std::optional<Eigen::Vector2d> tube_offset_m;
  TwinRobot robot = TwinRobot::kSimulated;
  /// The twin as built (its arm, its sensors' mounts); none: the controller's configuration.
  std::optional<hw::CellConfig> truth;
  /// The KUKA twin's program (.src; its .dat beside it).
  std::filesystem::path krl_program = DefaultKrlProgram();
  /// The KUKA twin in real time (each <Sen> within the cycle in wall time) instead of lock-step.
  bool real_time = false;

  static std::filesystem::path DefaultKrlProgram();
};

class TwinCell {
 public:
  /// Drops the pile (progress on err), activates the devices and, for the KUKA twin, starts the
  /// virtual controller and waits for it to connect. Throws binpick::Error with the reason when
  /// the program does not parse or the controller does not connect.
  static std::unique_ptr<TwinCell> Make(const hw::CellConfig& config, const TwinCellOptions& o,
                                        std::ostream& err);
  ~TwinCell();

  hw::CellConfig world_config;  // the truth: the tube where it really stands
  twin::CellWorld world;
  Eigen::Vector2d tube_offset_m = Eigen::Vector2d::Zero();

  hw::Robot& Robot();
  /// The arm's cycles, where the twin's sensors (and tests) sample.
  twin::ArmCycles& Arm();
  twin::SimulatedScanner& Scanner() { return *scanner_; }
  twin::SimulatedCamera& Camera() { return *camera_; }
  /// Every collision of the arm and tool so far (fixed cell and pellets), oldest first.
  std::vector<twin::Collision> Collisions() const;
  /// The simulated robot (--robot twin), else null.
  twin::SimulatedRobot* Simulated() { return simulated_.get(); }
  /// The KUKA twin's driver and controller (--robot kuka-twin), else null.
  hw::KukaRobot* Kuka() { return kuka_.get(); }
  twin::VirtualController* Controller() { return controller_.get(); }
  twin::ControllerArm* ControllerArm() { return arm_.get(); }
  /// The run is over: stops the KUKA twin's controller (the program ends; the link closes) and
  /// lets the world run on for `seconds` (the last pellet down the tube).
  void Finish(double seconds);
  /// What the KUKA twin's program ended with ("" while it runs, or without the KUKA twin).
  std::string ControllerOutcome() const;

 private:
  TwinCell(const hw::CellConfig& world_config, twin::CellWorld world);
  void StartKukaTwin(const TwinCellOptions& o, krl::Module program, std::vector<krl::Module> data);

  std::unique_ptr<twin::SimulatedRobot> simulated_;
  std::shared_ptr<twin::SimClock> clock_;
  std::unique_ptr<twin::ControllerArm> arm_;
  std::unique_ptr<hw::KukaRobot> kuka_;
  std::unique_ptr<twin::VirtualController> controller_;
  std::unique_ptr<twin::SimulatedScanner> scanner_;
  std::unique_ptr<twin::SimulatedCamera> camera_;
};

/// cell_factory.hpp's MakeTargetsTwinRig and MakeWorldTwinRig, in builds with the twin.
std::unique_ptr<Rig> MakeTwinRigOnTargets(const hw::CellConfig& truth,
                                          const hw::CalibrationTargets& targets, Needs needs,
                                          const TwinSensors& sensors);
std::unique_ptr<Rig> MakeTwinRigOnWorld(const hw::CellConfig& cfg, twin::CellWorld& world,
                                        const TwinSensors& sensors);

}  // namespace binpick::control::internal

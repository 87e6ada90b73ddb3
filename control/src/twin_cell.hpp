// The cell made of the twin's devices: a settled pile in a CellWorld, the simulated robot,
// scanner and camera, all active. The world's tube stands where the twin puts it - off its
// nominal position by a seeded offset within the configured uncertainty, as a real tube is - and
// the controller gets only the nominal configuration. Private to control/; twin builds only.
#pragma once

#include <memory>
#include <optional>
#include <ostream>

#include <Eigen/Core>

#include <binpick/hw/cell_config.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_camera.hpp>
#include <binpick/twin/sim_robot.hpp>
#include <binpick/twin/sim_scanner.hpp>

#include "twin_output.hpp"

namespace binpick::control::internal {

struct TwinCellOptions {
  PileArgs pile;
  /// The real tube's offset from the nominal (x, y in the base, m); none: seeded, within 70 % of
  /// the configured uncertainty.
  std::optional<Eigen::Vector2d> tube_offset_m;
};

struct TwinCell {
  hw::CellConfig world_config;  // the truth: the tube where it really stands
  twin::CellWorld world;
  twin::SimulatedRobot robot;
  twin::SimulatedScanner scanner;
  twin::SimulatedCamera camera;
  Eigen::Vector2d tube_offset_m = Eigen::Vector2d::Zero();

  /// Drops the pile (progress on err) and activates the devices.
  static std::unique_ptr<TwinCell> Make(const hw::CellConfig& config, const TwinCellOptions& o,
                                        std::ostream& err);
  ~TwinCell();

 private:
  TwinCell(const hw::CellConfig& world_config, twin::CellWorld world, std::uint64_t seed);
};

}  // namespace binpick::control::internal

// One scan on the twin, as the cell makes it: the camera image from the camera home pose, then
// a laser sweep of the boat in lanes; the profiles, the pose stream and the assembled cloud.
// Private to control/; only in builds with the twin.
#pragma once

#include <cstdint>
#include <ostream>
#include <utility>
#include <vector>

#include <binpick/control/boat_scan.hpp>
#include <binpick/hw/camera.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/robot.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_scanner.hpp>

namespace binpick::control::internal {

struct TwinScanOptions {
  double latency_ms = 0.0;  // the twin scanner's clock ahead of the pose clock
  std::uint64_t seed = 1;   // of the sensors' noise
  // What the PC believes (its calibration plans the lanes and assembles the cloud), when the
  // twin is built from another configuration (the cell as built); null: the twin's own.
  const hw::CellConfig* believed = nullptr;
};

struct TwinScan {
  hw::Image image;
  hw::Pose X_BaseCamera = hw::Pose::Identity();  // where the camera was for it
  std::vector<hw::ScanCommand> plan;             // the lanes
  BoatScan sweep;                                // profiles, poses, windows, cloud
  hw::ScannerInfo scanner;
};

/// Runs the scan on `world` (a simulated robot, camera and scanner made for it from cfg, the twin
/// as built; the lanes and the cloud from options.believed when given); progress lines
/// go to `err` when it is not null. Throws binpick::Error when the robot cannot do it.
TwinScan RunTwinScan(const hw::CellConfig& cfg, twin::CellWorld& world,
                     const TwinScanOptions& options, std::ostream* err);

}  // namespace binpick::control::internal

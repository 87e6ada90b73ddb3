// The laser sweep of the boat through the hardware interfaces, the same on the cell and the twin:
// the lanes, the profiles and poses they give, the cloud in the base frame, and whether it shows
// an empty boat.
#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/profile_scanner.hpp>
#include <binpick/hw/robot.hpp>
#include <binpick/perception/cloud.hpp>

namespace binpick::control {

/// The sweep of the boat: parallel lanes along its x, serpentine (every other one sweeps back
/// from where the last ended), each a linear move of the scanner at the configured scan speed, the
/// boat floor `standoff_m` from the scanner, the laser line across the boat; lanes close enough
/// that their lines overlap `top_m` above the floor. Then the strip along the wall the receiver
/// faces, which the wall shadows from it, again with the tool turned half a turn (the receiver is
/// taken to sit on the sensor's +y side, as on a scanCONTROL). Throws binpick::Error when the
/// standoff or the top lie outside the scanner's range, or the boat is turned away from the base's
/// x (the scan command sweeps along it).
std::vector<hw::ScanCommand> PlanBoatScan(const hw::CellConfig& config,
                                          const hw::ScannerInfo& scanner, double standoff_m,
                                          double top_m);

/// The standoff and top the cell scans with: the floor 3 mm inside the far end of the range, the
/// top 45 mm above the floor (three layers of pellets and some).
std::vector<hw::ScanCommand> DefaultBoatScan(const hw::CellConfig& config,
                                             const hw::ScannerInfo& scanner);

/// The tube's mouth as a small boat without walls, for the laser and perception: its floor the
/// mouth's rim (z up the base), wide enough for a pellet stuck in or across the mouth.
hw::BoatConfig MouthRegion(const hw::CellConfig& config, const Eigen::Vector3d& mouth_Base);

/// The sweep of the mouth's region (MouthRegion) as PlanBoatScan sweeps a boat: the rim 3 mm inside
/// the far end of the range, a pellet's diagonal and some above it seen.
std::vector<hw::ScanCommand> PlanMouthScan(const hw::CellConfig& config,
                                           const hw::ScannerInfo& scanner,
                                           const Eigen::Vector3d& mouth_Base);

struct BoatScan {
  std::vector<hw::Profile> profiles;
  std::vector<std::pair<hw::Timestamp, hw::Timestamp>> windows;  // each lane's sweep
  hw::PoseHistory poses{0, std::chrono::milliseconds(100)};
  perception::Cloud cloud;
  perception::AssemblyStats stats;
  std::uint64_t lost_profiles = 0;
};

/// Progress of a scan: lane (1-based), lanes, profiles so far.
using ScanProgress = std::function<void(int, int, std::size_t)>;

/// Runs the lanes with the scanner streaming, collects the profiles and the robot's poses after
/// every lane (the robot keeps its poses only for a while), and assembles the cloud. The robot
/// and the scanner must be active. Throws binpick::Error naming the lane when the robot does not
/// complete one (the scanner is stopped first); a scanner that fails throws its DeviceError.
BoatScan ScanBoat(hw::Robot& robot, hw::ProfileScanner& scanner, const hw::CellConfig& config,
                  const std::vector<hw::ScanCommand>& plan, std::chrono::milliseconds timeout,
                  const ScanProgress& progress = {});

struct EmptinessCheck {
  bool empty = false;
  double occupied_area_m2 = 0.0;  // of the interior, above the floor by more than the noise
  double highest_m = 0.0;         // above the floor
  double seen_fraction = 0.0;     // of the interior's area, something (floor included) seen
};

/// Whether a scan shows the boat empty: nothing above the floor (by more than floor_noise_m)
/// covering more than min_area_m2, away from the walls; and enough of the floor seen for the
/// answer to mean something (an unseen boat is not an empty one).
EmptinessCheck CheckEmpty(const perception::Cloud& cloud, const hw::BoatConfig& boat,
                          double floor_noise_m = 0.0015, double min_area_m2 = 8e-6);

}  // namespace binpick::control

// What the generated cell MJCF and the simulation that runs it agree on: collision categories,
// geom groups and names. Private to the twin.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include <binpick/hw/tool.hpp>
#include <binpick/twin/cell_world.hpp>

namespace binpick::twin::internal {

// MuJoCo 2.2 preallocates its contacts, constraint rows and scratch stack in mjData, sized by
// the model. Its automatic stack (about 6 njmax^2 numbers, 1.8 GB for 100 pellets) and the
// dense njmax^2 matrix cost seconds of page faults per model: the sizes follow the pile.
struct SolverSizes {
  std::size_t contacts = 0;  // nconmax
  std::size_t rows = 0;      // njmax
  std::size_t stack = 0;     // nstack, mjtNums
};
SolverSizes SolverSizesFor(std::size_t pellets, const PhysicsOptions& physics);

// BuildCellMjcf with given sizes. CellWorld compiles with small ones (the compiler's own
// mjData is then small) and sets the real ones on the model before it makes its data.
std::string BuildCellMjcf(const hw::CellConfig& config, const std::vector<hw::Pose>& X_BasePellets,
                          const PhysicsOptions& physics, const std::filesystem::path& arm_mjcf,
                          const SolverSizes& sizes, const CalibrationTargets& targets);

// Collision categories. MuJoCo makes a contact between two geoms when (contype1 & conaffinity2)
// or (contype2 & conaffinity1) is non-zero: each category's contype is its own bit and its
// conaffinity the categories it touches.
//   fixed   the boat, table, tube, collector and floor: never each other, nothing fixed moves
//   asleep  pellets at rest, held still (CellWorld's sleeping): touch only what moves
//   awake   pellets the physics moves: touch everything
//   robot   the arm and the tool: never themselves (the arm is driven, not simulated)
//   held    the pellet on the cup: touches everything but the robot it hangs on
inline constexpr int kFixedBit = 1;
inline constexpr int kAsleepBit = 2;
inline constexpr int kAwakeBit = 4;
inline constexpr int kRobotBit = 8;
inline constexpr int kHeldBit = 16;
// The boat's walls twice: thick proxies for the pellets (a pellet pressed into a 3 mm box would
// be pushed out through its far side), and the true sheet for the robot, whose collisions must be
// those of the real cell.
inline constexpr int kBoatProxyBit = 32;  // touches the pellets only
inline constexpr int kBoatSheetBit = 64;  // touches the robot only
inline constexpr int kBoatProxyAffinity =
    kAwakeBit | kHeldBit;  // as kFixedAffinity, less the robot
inline constexpr int kBoatSheetAffinity = kRobotBit;
inline constexpr int kFixedAffinity = kAwakeBit | kRobotBit | kHeldBit;
inline constexpr int kAsleepAffinity = kAwakeBit | kRobotBit | kHeldBit;
inline constexpr int kAwakeAffinity = kFixedBit | kAsleepBit | kAwakeBit | kRobotBit | kHeldBit;
inline constexpr int kRobotAffinity = kFixedBit | kAsleepBit | kAwakeBit;
inline constexpr int kHeldAffinity = kFixedBit | kAsleepBit | kAwakeBit | kHeldBit;

// Geom groups: what pictures and ray casts see.
inline constexpr int kFixedGroup = 1;          // boat, table, tube, collector, floor
inline constexpr int kRobotGroup = 2;          // arm and tool
inline constexpr int kPelletGroup = 3;         // pellets
inline constexpr int kCollisionOnlyGroup = 4;  // invisible collision proxies

// Names in the generated model.
inline constexpr const char* kTcpBody = "tcp";  // the suction cup's tip, frame X_FlangeTcp
inline constexpr const char* kCupGeom = "tool_cup";
inline std::string PelletName(int i) { return "pellet_" + std::to_string(i); }
inline std::string SuctionWeldName(int i) { return "suction_" + std::to_string(i); }

// Tool dimensions the configuration does not hold, m.
inline constexpr double kCupLength = hw::kCupLength_m;  // bellows cup below the rod
inline constexpr double kCollectorDepth = 0.1;
inline constexpr double kCollectorWidth = 0.14;
inline constexpr double kCollectorPad =
    0.02;  // the damping pad on its floor  // square, inside: holds a few hundred pellets
inline constexpr double kCollectorGap = 0.005;  // between the tube's end and the collector's rim

}  // namespace binpick::twin::internal

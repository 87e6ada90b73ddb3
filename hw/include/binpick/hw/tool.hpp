// The tool on the flange as simple solids: what the twin simulates and what the pick planner
// checks for collisions, from one description so that the two cannot disagree.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/pose.hpp>

namespace binpick::hw {

/// Bellows cup length below the rod, m (the configuration holds its diameter).
inline constexpr double kCupLength_m = 0.012;

struct ToolSolid {
  enum class Kind { kCylinder, kBox };
  std::string name;  // "tool_plate", "tool_rod", "tool_cup", "scanner_housing", "camera_housing"
  Kind kind = Kind::kBox;
  Pose X_FlangeSolid = Pose::Identity();  // its centre; a cylinder's axis is its z
  /// Box: half sizes along x, y, z. Cylinder: radius, radius, half length. m.
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Zero();
};

/// The mounting plate, the rod from the plate to the cup, the cup (ending at the TCP), the
/// scanCONTROL 29xx housing (about 96 x 33 x 85 mm, long along the scanner's y where laser and
/// receiver sit side by side) behind the scanner frame, and the Basler ace with lens
/// (29 x 29 x 70 mm) behind the camera's optical centre. In the flange frame.
std::vector<ToolSolid> ToolSolids(const CellConfig& config);

}  // namespace binpick::hw

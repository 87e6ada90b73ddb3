// How a pellet lies, by the angle between its axis and the vertical (either way up): what the
// twin's ground truth records and what perception reports, so that the two compare.
#pragma once

#include <string_view>

#include <Eigen/Core>

#include <binpick/hw/pose.hpp>

namespace binpick::hw {

enum class PelletPosture { kStanding, kLying, kSlanted };

std::string_view ToString(PelletPosture posture);

/// Standing below this axis angle from the vertical, lying above 90 deg minus it.
inline constexpr double kPostureToleranceRad = DegToRad(15.0);

/// The posture of a pellet whose axis (either sign, any length but zero) is axis_Base.
PelletPosture PostureOfAxis(const Eigen::Vector3d& axis_Base);

}  // namespace binpick::hw

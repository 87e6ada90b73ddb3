#include <algorithm>
#include <cmath>

#include <binpick/hw/pellet_posture.hpp>

namespace binpick::hw {

std::string_view ToString(PelletPosture posture) {
  switch (posture) {
    case PelletPosture::kStanding:
      return "standing";
    case PelletPosture::kLying:
      return "lying";
    case PelletPosture::kSlanted:
      return "slanted";
  }
  return "?";
}

PelletPosture PostureOfAxis(const Eigen::Vector3d& axis_Base) {
  const double tilt = std::acos(std::min(1.0, std::abs(axis_Base.normalized().z())));
  if (tilt < kPostureToleranceRad) return PelletPosture::kStanding;
  if (tilt > kPi / 2 - kPostureToleranceRad) return PelletPosture::kLying;
  return PelletPosture::kSlanted;
}

}  // namespace binpick::hw

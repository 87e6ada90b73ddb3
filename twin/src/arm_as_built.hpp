// The arm's MJCF as built: its body tree with a real arm's errors (hw::RobotAsBuilt) written into
// it, for the cell's model (cell_mjcf.cpp) and ArmModel alike.
#pragma once

#include <string>

#include <binpick/hw/cell_config.hpp>

namespace tinyxml2 {
class XMLElement;
}

namespace binpick::twin::internal {

// Moves the body `kr5_base` (under `root`) to the real base, shifts the body of each joint A1..A6
// by its origin error and turns it about the joint's axis (its z) by the joint's zero offset: the
// joint then reads q where the link stands at q + offset. Throws binpick::Error naming `where`
// when a body's pose is given in a form other than pos with euler or quat.
void ApplyArmAsBuilt(tinyxml2::XMLElement& root, const hw::RobotAsBuilt& as_built,
                     const std::string& where);

}  // namespace binpick::twin::internal

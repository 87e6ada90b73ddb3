// What the twin's sensors read of a CellWorld: MuJoCo's model and data, as they are now.
// Private to the twin (the public headers stay free of MuJoCo).
#pragma once

#include <mujoco/mujoco.h>

#include <binpick/twin/cell_world.hpp>

namespace binpick::twin::internal {

struct WorldAccess {
  static const mjModel* Model(const CellWorld& world);
  static const mjData* Data(const CellWorld& world);
};

}  // namespace binpick::twin::internal

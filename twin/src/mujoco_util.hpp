// Small helpers around MuJoCo's C API, private to the twin.
#pragma once

#include <memory>
#include <string>

#include <mujoco/mujoco.h>

namespace binpick::twin::internal {

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

/// Sends MuJoCo's warnings to binpick's log (spdlog) instead of stdout and MUJOCO_LOG.TXT.
void RouteMujocoMessages();

/// Compiles MJCF text (files it includes are read from disk). Throws binpick::Error with
/// MuJoCo's message, naming `what`.
ModelPtr LoadMjcfText(const std::string& xml, const std::string& what);

}  // namespace binpick::twin::internal

// Small helpers around MuJoCo's C API, private to the twin.
#pragma once

#include <memory>
#include <string>

#include <mujoco/mujoco.h>

#include <binpick/hw/pose.hpp>

namespace binpick::twin::internal {

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

/// A pose from MuJoCo's position and row-major rotation matrix (xpos/xmat and the like).
inline hw::Pose PoseFrom(const mjtNum* pos, const mjtNum* mat) {
  Eigen::Matrix3d R;
  R << mat[0], mat[1], mat[2], mat[3], mat[4], mat[5], mat[6], mat[7], mat[8];
  return hw::MakePose(Eigen::Vector3d(pos[0], pos[1], pos[2]), R);
}

/// Sends MuJoCo's warnings to binpick's log (spdlog) instead of stdout and MUJOCO_LOG.TXT,
/// and its large allocations to huge pages. Once per process; before models are made.
void RouteMujocoMessages();

/// Compiles MJCF text (files it includes are read from disk). Throws binpick::Error with
/// MuJoCo's message, naming `what`.
ModelPtr LoadMjcfText(const std::string& xml, const std::string& what);

}  // namespace binpick::twin::internal

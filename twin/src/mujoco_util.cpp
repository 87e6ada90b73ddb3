#include "mujoco_util.hpp"

#include <array>
#include <cstring>

#include <spdlog/spdlog.h>

#include <binpick/hw/errors.hpp>

namespace binpick::twin::internal {

namespace {
// MuJoCo prints warnings to stdout and appends them to MUJOCO_LOG.TXT in the working folder:
// into binpick's log instead. (The count in mjData.warning is what the twin checks.)
void LogWarning(const char* message) { spdlog::warn("mujoco: {}", message); }
}  // namespace

void RouteMujocoMessages() { mju_user_warning = LogWarning; }

ModelPtr LoadMjcfText(const std::string& xml, const std::string& what) {
  RouteMujocoMessages();
  // MuJoCo 2.2 compiles from a file name; an in-memory virtual file system holds the text.
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* name = "binpick_generated.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), name, static_cast<int>(xml.size())) != 0) {
    throw Error("twin: cannot hold the generated " + what + " model in MuJoCo's VFS");
  }
  const int index = mj_findFileVFS(vfs.get(), name);
  std::memcpy(vfs->filedata[index], xml.data(), xml.size());
  std::array<char, 2048> error{};
  ModelPtr model(mj_loadXML(name, vfs.get(), error.data(), static_cast<int>(error.size())));
  mj_deleteVFS(vfs.get());
  if (!model)
    throw Error("twin: MuJoCo rejected the generated " + what + " model: " + error.data());
  return model;
}

}  // namespace binpick::twin::internal

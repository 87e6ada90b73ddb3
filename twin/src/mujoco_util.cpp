#include "mujoco_util.hpp"

#include <array>
#include <cstdlib>
#include <cstring>
#include <mutex>

#include <spdlog/spdlog.h>
#include <sys/mman.h>

#include <binpick/hw/errors.hpp>

namespace binpick::twin::internal {

namespace {
// MuJoCo prints warnings to stdout and appends them to MUJOCO_LOG.TXT in the working folder:
// into binpick's log instead. (The count in mjData.warning is what the twin checks.)
void LogWarning(const char* message) { spdlog::warn("mujoco: {}", message); }

// mjData is one block of hundreds of MB for a full boat (constraint rows squared), zeroed when
// it is made. In 4 KiB pages that zeroing was 1.9 s of page faults on this project's machines:
// large blocks are asked for in transparent huge pages. Both kinds of block are std::free-able,
// as MuJoCo's own are, so blocks from before this was installed are freed alike.
void* Allocate(std::size_t size) {
  constexpr std::size_t kHuge = std::size_t{2} << 20;
  if (size >= 4 * kHuge) {
    const std::size_t rounded = (size + kHuge - 1) / kHuge * kHuge;
    void* p = std::aligned_alloc(kHuge, rounded);
    if (p) madvise(p, rounded, MADV_HUGEPAGE);  // advice only: without it, small pages
    return p;
  }
  constexpr std::size_t kAlign = 64;
  return std::aligned_alloc(kAlign, (size + kAlign - 1) / kAlign * kAlign);
}
void Free(void* p) { std::free(p); }
}  // namespace

void RouteMujocoMessages() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_warning = LogWarning;
    mju_user_malloc = Allocate;
    mju_user_free = Free;
  });
}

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

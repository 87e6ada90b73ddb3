// A saved scan folder, as binpick scan and scanner grab write it and binpick detect reads it:
// profiles.bin (the raw profiles), poses.csv (the robot's pose stream), scan.json (the sweep
// windows and what the scan was). Reading is strict: each file a regular file whose contents
// agree with themselves (perception/cloud.hpp), the windows in order, and what the profiles and
// poses make together is classified, so that broken input is never reported as an empty boat.
// Private to control/.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/pose_history.hpp>
#include <binpick/hw/profile_scanner.hpp>
#include <binpick/perception/cloud.hpp>

namespace binpick::control::internal {

using SweepWindows = std::vector<std::pair<hw::Timestamp, hw::Timestamp>>;

/// The sweep windows of a scan.json ("lanes": sweep_begin_ns, sweep_end_ns on the pose clock):
/// each begins before it ends, and after the one before has ended. Throws binpick::Error naming
/// `name`, the lane and the key.
SweepWindows ParseScanJson(std::string_view text, const std::string& name);

/// Below this fraction of the profiles with a pose, detect warns that the scan may be cut short.
inline constexpr double kMinPosedFraction = 0.9;

struct ScanFolder {
  std::vector<hw::Profile> profiles;
  hw::PoseHistory poses{0, std::chrono::milliseconds(100)};
  SweepWindows windows;  // empty: scan.json is absent (every profile used; a warning)
  perception::Cloud cloud;
  perception::AssemblyStats stats;
  std::vector<std::string> warnings;
};

/// Reads the folder and assembles its cloud. Throws binpick::Error for input that cannot make a
/// cloud, saying which case it is: no profiles; no profile matched a pose (their stamps and the
/// poses' given); every profile a dropout; profiles out of order. An empty boat is no error: a
/// cloud of the boat's floor is still a cloud.
ScanFolder LoadScanFolder(const std::filesystem::path& dir, const hw::CellConfig& cfg);

}  // namespace binpick::control::internal

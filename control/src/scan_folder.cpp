#include "scan_folder.hpp"

#include <cstdio>

#include <nlohmann/json.hpp>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>

namespace binpick::control::internal {

namespace {

std::string Ns(hw::Timestamp t) { return std::to_string(t.count()) + " ns"; }

std::string Percent(std::size_t part, std::size_t whole) {
  char text[32];
  std::snprintf(text, sizeof text, "%.0f %%",
                whole ? 100.0 * static_cast<double>(part) / static_cast<double>(whole) : 0.0);
  return text;
}

}  // namespace

SweepWindows ParseScanJson(std::string_view text, const std::string& name) {
  nlohmann::json summary;
  try {
    summary = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw Error(name + ": not JSON: " + e.what());
  }
  if (!summary.is_object() || !summary.contains("lanes") || !summary["lanes"].is_array())
    throw Error(name + ": lanes: expected a list of the sweeps");
  if (summary["lanes"].empty()) throw Error(name + ": lanes: the list is empty (no sweep)");
  SweepWindows windows;
  for (std::size_t i = 0; i < summary["lanes"].size(); ++i) {
    const nlohmann::json& lane = summary["lanes"][i];
    const std::string where = name + ": lanes[" + std::to_string(i) + "]";
    std::int64_t ends[2] = {};
    const char* const keys[2] = {"sweep_begin_ns", "sweep_end_ns"};
    for (int k = 0; k < 2; ++k) {
      if (!lane.is_object() || !lane.contains(keys[k]))
        throw Error(where + ": " + keys[k] + " is missing");
      const nlohmann::json& v = lane[keys[k]];
      if (!v.is_number_integer() || v.get<std::int64_t>() < 0)
        throw Error(where + ": " + keys[k] +
                    ": expected a stamp in ns (an integer, not negative), got " + v.dump());
      ends[k] = v.get<std::int64_t>();
    }
    const hw::Timestamp begin(ends[0]), end(ends[1]);
    if (!(begin < end))
      throw Error(where + ": the sweep begins at " + Ns(begin) + ", not before it ends (" +
                  Ns(end) + ")");
    if (!windows.empty() && begin < windows.back().second)
      throw Error(where + ": the sweep begins at " + Ns(begin) + ", before the one before ends (" +
                  Ns(windows.back().second) + ")");
    windows.emplace_back(begin, end);
  }
  return windows;
}

ScanFolder LoadScanFolder(const std::filesystem::path& dir, const hw::CellConfig& cfg) {
  ScanFolder s;
  s.profiles = perception::ReadProfiles(dir / "profiles.bin");
  s.poses = perception::ReadPosesCsv(dir / "poses.csv");
  const std::filesystem::path summary = dir / "scan.json";
  std::error_code e;
  if (std::filesystem::exists(summary, e)) {
    s.windows = ParseScanJson(hw::ReadRegularFile(summary, 64u << 20), summary.string());
  } else {
    s.warnings.push_back("no " + summary.string() +
                         ": its sweep windows are unknown, so every profile is used, those taken "
                         "while the robot moved between lanes too");
  }
  const std::size_t n = s.profiles.size();
  if (n == 0) throw Error((dir / "profiles.bin").string() + " has no profiles");
  s.cloud = perception::AssembleCloud(s.profiles, s.poses, cfg.calibration, s.windows, &s.stats);
  const perception::AssemblyStats& st = s.stats;
  const std::size_t in_order = n - st.profiles_out_of_order;
  if (st.profiles_out_of_order * 2 > n)
    throw Error((dir / "profiles.bin").string() + ": " + std::to_string(st.profiles_out_of_order) +
                " of " + std::to_string(n) +
                " profiles are stamped at or before the one before (the stamps do not rise: "
                "first " +
                Ns(s.profiles.front().stamp) + ", last " + Ns(s.profiles.back().stamp) + ")");
  const std::size_t considered = in_order - st.profiles_outside_window;
  if (st.profiles_used == 0) {
    if (considered == 0)
      throw Error("no profile lies in a sweep window of " + summary.string() + " (profiles " +
                  Ns(s.profiles.front().stamp) + " to " + Ns(s.profiles.back().stamp) +
                  " on the scanner's clock)");
    const auto offset =
        std::chrono::duration_cast<hw::Timestamp>(cfg.calibration.scanner_time_offset);
    throw Error("no profile matched a pose: the profiles are stamped " +
                Ns(s.profiles.front().stamp - offset) + " to " +
                Ns(s.profiles.back().stamp - offset) + " on the pose clock, the poses in " +
                (dir / "poses.csv").string() + " run " + Ns(s.poses.Begin()) + " to " +
                Ns(s.poses.End()));
  }
  if (st.points == 0)
    throw Error("every profile is a dropout: none of the " + std::to_string(st.profiles_used) +
                " profiles with a pose has a point that reflected (" +
                (dir / "profiles.bin").string() + ")");
  if (static_cast<double>(st.profiles_used) < kMinPosedFraction * static_cast<double>(considered))
    s.warnings.push_back("only " + std::to_string(st.profiles_used) + " of " +
                         std::to_string(considered) + " profiles on the sweeps (" +
                         Percent(st.profiles_used, considered) +
                         ") have a pose: poses.csv may be cut short, and pellets be missed");
  if (st.profiles_out_of_order > 0)
    s.warnings.push_back(std::to_string(st.profiles_out_of_order) +
                         " profiles are stamped at or before the one before and were left out");
  return s;
}

}  // namespace binpick::control::internal

// What the commands write, on the twin and on the cell alike: the output folder, the report's
// controller part, and the pictures (a scan's height map, its detections, a clearing's run). The
// pictures are drawn in pictures.hpp. Private to control/.
#pragma once

#include <filesystem>
#include <functional>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include <binpick/control/cell_controller.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>
#include <binpick/perception/fusion.hpp>

#include "pictures.hpp"

namespace binpick::hw {
class KukaRobot;
}

namespace binpick::control::internal {

/// Creates the folder and checks now, not after a long simulation, that it can be written.
std::filesystem::path PrepareOutputFolder(const std::string& folder);

/// Writes text; throws binpick::Error naming the file when it cannot (disk full included).
void WriteText(const std::filesystem::path& file, const std::string& text);

/// The pictures of a clearing run, in its report folder: the camera's first image and the first
/// scan with its detections, the tube's mouth found and its last view (and what changed in it when
/// it was not clear), the last scan's detections, and the last scan's cloud when the boat was not
/// cleared. What an earlier run left in the folder is removed first: it would pass for this run's.
class ClearPictures {
 public:
  ClearPictures(const hw::CellConfig& config, std::filesystem::path folder);
  /// Callbacks that write them as the run goes; `progress` is left for the caller.
  ClearObserver Observer();
  /// At the end: the last scan's detections, and its cloud (last_scan.ply) unless `success`.
  void Finish(bool success);
  /// The pictures written, by file name.
  nlohmann::json List() const;

 private:
  hw::CellConfig config_;
  std::filesystem::path folder_;
  perception::Cloud last_cloud_;
  perception::DetectResult last_detections_;
};

/// A progress callback that writes the line `line` makes whenever a pellet was placed or a scan
/// taken (not after every state).
std::function<void(const ClearReport&, CellState)> ProgressLines(
    std::ostream& err, std::function<std::string(const ClearReport&, CellState)> line);
/// What every progress line counts: "placed 3 | picks 3/4 attempts | failures 1 | scans 2".
std::string ProgressCounts(const ClearReport& r);

/// The KUKA link's counters and answer latency (µs) as report.json carries them.
nlohmann::json KukaLinkJson(const hw::KukaRobot& robot);

/// The cell controller's report as report.json carries it: counts, times (s), the tube's mouth
/// (mm), the log.
nlohmann::json ControllerReportJson(const ClearReport& r);

/// What fusion did (counts per outcome, the mean shift in mm): report.json's and
/// eval_perception.json's "fusion" records.
nlohmann::json FusionStatsJson(const perception::FusionStats& s);

}  // namespace binpick::control::internal

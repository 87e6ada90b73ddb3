// What the commands write, on the twin and on the cell alike: a clearing run's outputs, the
// report's controller part, and the pictures (a scan's height map, its detections, a clearing's
// run). The pictures are drawn in pictures.hpp. Private to control/.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/cell_controller.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>
#include <binpick/perception/fusion.hpp>

#include "pictures.hpp"

namespace binpick::hw {
class KukaRobot;
}

namespace binpick::control::internal {

/// Writes text; throws binpick::Error naming the file when it cannot (disk full included).
void WriteText(const std::filesystem::path& file, const std::string& text);

/// The outputs of a clearing run, in its report folder: report.json and the pictures - the
/// camera's first image and the first scan with its detections, the tube's mouth found and its
/// last view (and what changed in it when it was not clear), the last scan's detections, and the
/// last scan's cloud when the boat was not cleared. What an earlier run left of them is removed
/// first (it would pass for this run's); they are staged as the run goes and appear together at
/// Commit: a run that fails (throws) leaves none of them, and says so on the log.
class ClearPictures {
 public:
  /// `err`: where a run that did not finish says that it wrote nothing.
  ClearPictures(const hw::CellConfig& config, std::filesystem::path folder, std::ostream& err);
  ~ClearPictures();
  ClearPictures(const ClearPictures&) = delete;
  ClearPictures& operator=(const ClearPictures&) = delete;
  /// Callbacks that write them as the run goes (the tube's last view is kept and written at
  /// Finish); `progress` is left for the caller.
  ClearObserver Observer();
  /// At the end: the last scan's detections, the tube's last view (and its last change), and the
  /// last scan's cloud (last_scan.ply) unless `success`.
  void Finish(bool success);
  /// The pictures written, by file name.
  nlohmann::json List() const;
  /// Writes report.json and moves every output into the folder; returns report.json's path.
  std::filesystem::path Commit(const std::string& report_json);
  /// Another of the run's pictures (one of their names), written by `f` to the path it is given.
  void Write(const std::string& name, const std::function<void(const std::filesystem::path&)>& f);

 private:
  hw::CellConfig config_;
  std::ostream& err_;
  std::unique_ptr<hw::OutputSet> outputs_;
  std::vector<std::string> written_;
  bool committed_ = false;
  perception::Cloud last_cloud_;
  perception::DetectResult last_detections_;
  // The tube's last view (and its change mask when it was not clear), kept until Finish: a view
  // comes with every drop, and encoding each as PNG cost a sixth of a twin's clearing.
  hw::Image tube_last_view_;
  perception::TubeMouth tube_last_mouth_;
  hw::Image tube_last_change_;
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

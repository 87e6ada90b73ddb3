#include "clear_output.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <iterator>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/kuka_robot.hpp>
#include <binpick/hw/png.hpp>

#include "pictures.hpp"

namespace binpick::control::internal {

void WriteText(const std::filesystem::path& file, const std::string& text) {
  hw::WriteFileWhole(file, text);
}

namespace {

const char* const kPictures[] = {
    "first_image.png", "first_scan_detections.png", "tube_mouth.png",  "tube_last_view.png",
    "tube_change.png", "last_scan_detections.png",  "final_state.png", "final_overview.png"};

}  // namespace

ClearPictures::ClearPictures(const hw::CellConfig& config, std::filesystem::path folder,
                             std::ostream& err)
    : config_(config), err_(err) {
  std::vector<std::string> names(std::begin(kPictures), std::end(kPictures));
  names.push_back("report.json");
  names.push_back("last_scan.ply");
  outputs_ = std::make_unique<hw::OutputSet>(std::move(folder), std::move(names));
}

ClearPictures::~ClearPictures() {
  if (!committed_) {
    err_ << "binpick clear: the run did not finish: nothing written to "
         << outputs_->Folder().string() << "\n";
  }
}

void ClearPictures::Write(const std::string& name,
                          const std::function<void(const std::filesystem::path&)>& f) {
  f(outputs_->Stage(name));
  if (std::find(written_.begin(), written_.end(), name) == written_.end()) written_.push_back(name);
}

ClearObserver ClearPictures::Observer() {
  ClearObserver o;
  o.first_scan = [this](const perception::Cloud& cloud, const perception::DetectResult& d,
                        const hw::Image& image, const perception::CameraModel&) {
    Write("first_scan_detections.png",
          [&](const std::filesystem::path& f) { WriteDetectionPng(cloud, d, config_, f); });
    Write("first_image.png", [&](const std::filesystem::path& f) { hw::WriteGreyPng(image, f); });
  };
  o.scanned = [this](const perception::Cloud& cloud, const perception::DetectResult& d) {
    last_cloud_ = cloud;
    last_detections_ = d;
  };
  o.tube_located = [this](const hw::Image& image, const perception::TubeMouth& m) {
    Write("tube_mouth.png", [&](const std::filesystem::path& f) { WriteTubePng(image, m, f); });
  };
  o.tube_checked = [this](const hw::Image& image, const perception::TubeMouth& m,
                          const perception::ImageChange& change, bool clear) {
    // The last view of the tube, and the changes in it (white) when it was not clear: kept, and
    // written at Finish.
    tube_last_view_ = image;
    tube_last_mouth_ = m;
    if (!clear && !change.mask.empty()) {
      tube_last_change_ = image;
      tube_last_change_.pixels = change.mask;
    }
  };
  return o;
}

void ClearPictures::Finish(bool success) {
  if (!tube_last_view_.pixels.empty()) {
    Write("tube_last_view.png", [&](const std::filesystem::path& f) {
      WriteTubePng(tube_last_view_, tube_last_mouth_, f);
    });
  }
  if (!tube_last_change_.pixels.empty()) {
    Write("tube_change.png",
          [&](const std::filesystem::path& f) { hw::WriteGreyPng(tube_last_change_, f); });
  }
  if (last_cloud_.Size() == 0) return;
  Write("last_scan_detections.png", [&](const std::filesystem::path& f) {
    WriteDetectionPng(last_cloud_, last_detections_, config_, f);
  });
  if (!success) {
    Write("last_scan.ply",
          [&](const std::filesystem::path& f) { perception::WritePly(last_cloud_, f); });
  }
}

nlohmann::json ClearPictures::List() const {
  nlohmann::json pictures = nlohmann::json::array();
  for (const char* p : kPictures)
    if (std::find(written_.begin(), written_.end(), p) != written_.end()) pictures.push_back(p);
  return pictures;
}

std::filesystem::path ClearPictures::Commit(const std::string& report_json) {
  hw::WriteFileWhole(outputs_->Stage("report.json"), report_json);
  outputs_->Commit();
  committed_ = true;
  return outputs_->Final("report.json");
}

std::function<void(const ClearReport&, CellState)> ProgressLines(
    std::ostream& err, std::function<std::string(const ClearReport&, CellState)> line) {
  return [&err, line = std::move(line), removed = -1, scans = -1](const ClearReport& r,
                                                                  CellState state) mutable {
    if (r.pellets_removed == removed && r.scans == scans) return;
    removed = r.pellets_removed;
    scans = r.scans;
    err << line(r, state) << "\n" << std::flush;
  };
}

std::string ProgressCounts(const ClearReport& r) {
  char text[200];
  std::snprintf(text, sizeof text, "placed %d | picks %d/%d attempts | failures %d | scans %d",
                r.pellets_removed, r.picks, r.attempts, r.seal_failures + r.lost_in_transit,
                r.scans);
  std::string line = text;
  if (r.jams > 0) {
    std::snprintf(text, sizeof text, " | jams %d (%d cleared)", r.jams, r.jams_recovered);
    line += text;
  }
  return line;
}

nlohmann::json KukaLinkJson(const hw::KukaRobot& robot) {
  const hw::KukaLinkStats s = robot.LinkStats();
  const hw::LatencySummary l = robot.Latency();
  const auto us = [](std::chrono::nanoseconds t) {
    return std::chrono::duration<double, std::micro>(t).count();
  };
  return {{"frames", s.frames},
          {"answered", s.answered},
          {"malformed", s.malformed},
          {"silences", s.silences},
          {"gaps", s.gaps},
          {"longest_gap_ms", s.longest_gap.count()},
          {"documents_skipped", s.skipped},
          {"refused_peers", s.refused_peers},
          {"answer_latency_us", {{"p50", us(l.p50)}, {"p99", us(l.p99)}, {"max", us(l.max)}}}};
}

nlohmann::json FusionStatsJson(const perception::FusionStats& s) {
  return {{"detections", s.detections},     {"whole", s.complete},
          {"refined_by_circle", s.circles}, {"refined_by_line", s.lines},
          {"no_edge", s.no_edge},           {"too_far", s.too_far},
          {"not_in_image", s.not_tried},    {"mean_shift_mm", s.mean_shift_m * 1e3}};
}

nlohmann::json ControllerReportJson(const ClearReport& r) {
  return {{"cleared", r.cleared},
          {"stop_reason", r.stop_reason},
          {"pellets_placed_by_controller", r.pellets_removed},
          {"placements_confirmed", r.placements_confirmed},
          {"tube_laser_from_camera_mm", r.tube_laser_offset_m * 1e3},
          {"side_drop_correction_mm",
           {r.side_drop_correction_m.x() * 1e3, r.side_drop_correction_m.y() * 1e3}},
          {"jams", r.jams},
          {"jam_tries", r.jam_tries},
          {"jams_recovered", r.jams_recovered},
          {"jams_unrecovered", r.jams_unrecovered},
          {"jam_outcomes", r.jam_outcomes},
          {"attempts", r.attempts},
          {"picks", r.picks},
          {"grasp_success", r.attempts > 0 ? static_cast<double>(r.picks) / r.attempts : 0.0},
          {"seal_failures", r.seal_failures},
          {"lost_in_transit", r.lost_in_transit},
          {"pick_refusals", r.pick_refusals},
          {"grasps_rejected", r.grasps_rejected},
          {"tilted_grasps", r.tilted_grasps},
          {"robot_faults", r.robot_faults},
          {"held_pellet_at_stop", r.held_pellet_at_stop},
          {"held_pellet_put_back", r.held_pellet_put_back},
          {"stop_requested_by", r.stop_requested_by},
          {"pauses", r.pauses},
          {"paused_s", r.paused_s},
          {"scans", r.scans},
          {"hypotheses", r.hypotheses},
          {"hypotheses_dropped_by_disturbance", r.hypotheses_dropped},
          {"large_disturbances", r.large_disturbances},
          {"fusion",
           [&] {
             nlohmann::json f = FusionStatsJson(r.fusion_stats);
             f["on"] = r.fusion;
             return f;
           }()},
          {"cycle_time_s_mean", r.pellets_removed > 0 ? r.total_s / r.pellets_removed : 0.0},
          {"time_s",
           {{"scan", r.scan_s},
            {"perception", r.perception_s},
            {"motion", r.motion_s},
            {"motion_to_camera_poses", r.camera_moves_s},
            {"motion_picks", r.pick_moves_s},
            {"motion_drops", r.drop_moves_s},
            {"camera", r.camera_s}}},
          {"tube_mouth_found_mm",
           {r.tube_mouth_Base.x() * 1e3, r.tube_mouth_Base.y() * 1e3, r.tube_mouth_Base.z() * 1e3}},
          {"log", r.log}};
}

}  // namespace binpick::control::internal

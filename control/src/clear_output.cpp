#include "clear_output.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/kuka_robot.hpp>
#include <binpick/hw/png.hpp>

#include "pictures.hpp"

namespace binpick::control::internal {

std::filesystem::path PrepareOutputFolder(const std::string& folder) {
  const std::filesystem::path out(folder);
  std::error_code error;
  std::filesystem::create_directories(out, error);
  const std::filesystem::path probe = out / ".binpick_write_test";
  if (error || !std::ofstream(probe)) {
    throw binpick::Error("cannot write to the output folder '" + out.string() +
                         "': " + (error ? error.message() : std::string("permission denied")));
  }
  std::filesystem::remove(probe, error);
  return out;
}

void WriteText(const std::filesystem::path& file, const std::string& text) {
  hw::WriteFileWhole(file, text);
}

namespace {

const char* const kPictures[] = {
    "first_image.png", "first_scan_detections.png", "tube_mouth.png",  "tube_last_view.png",
    "tube_change.png", "last_scan_detections.png",  "final_state.png", "final_overview.png"};

}  // namespace

ClearPictures::ClearPictures(const hw::CellConfig& config, std::filesystem::path folder)
    : config_(config), folder_(std::move(folder)) {
  for (const char* stale : kPictures) {
    std::error_code ignored;
    std::filesystem::remove(folder_ / stale, ignored);
  }
  for (const char* stale : {"report.json", "last_scan.ply"}) {
    std::error_code ignored;
    std::filesystem::remove(folder_ / stale, ignored);
  }
}

ClearObserver ClearPictures::Observer() {
  ClearObserver o;
  o.first_scan = [this](const perception::Cloud& cloud, const perception::DetectResult& d,
                        const hw::Image& image, const perception::CameraModel&) {
    WriteDetectionPng(cloud, d, config_, folder_ / "first_scan_detections.png");
    hw::WriteGreyPng(image, folder_ / "first_image.png");
  };
  o.scanned = [this](const perception::Cloud& cloud, const perception::DetectResult& d) {
    last_cloud_ = cloud;
    last_detections_ = d;
  };
  o.tube_located = [this](const hw::Image& image, const perception::TubeMouth& m) {
    WriteTubePng(image, m, folder_ / "tube_mouth.png");
  };
  o.tube_checked = [this](const hw::Image& image, const perception::TubeMouth& m,
                          const perception::ImageChange& change, bool clear) {
    // The last view of the tube, and the changes in it (white) when it was not clear.
    WriteTubePng(image, m, folder_ / "tube_last_view.png");
    if (!clear && !change.mask.empty()) {
      hw::Image mask = image;
      mask.pixels = change.mask;
      hw::WriteGreyPng(mask, folder_ / "tube_change.png");
    }
  };
  return o;
}

void ClearPictures::Finish(bool success) {
  if (last_cloud_.Size() == 0) return;
  WriteDetectionPng(last_cloud_, last_detections_, config_, folder_ / "last_scan_detections.png");
  if (!success) perception::WritePly(last_cloud_, folder_ / "last_scan.ply");
}

nlohmann::json ClearPictures::List() const {
  nlohmann::json pictures = nlohmann::json::array();
  for (const char* p : kPictures)
    if (std::filesystem::exists(folder_ / p)) pictures.push_back(p);
  return pictures;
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
  char text[160];
  std::snprintf(text, sizeof text, "placed %d | picks %d/%d attempts | failures %d | scans %d",
                r.pellets_removed, r.picks, r.attempts, r.seal_failures + r.lost_in_transit,
                r.scans);
  return text;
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
          {"attempts", r.attempts},
          {"picks", r.picks},
          {"grasp_success", r.attempts > 0 ? static_cast<double>(r.picks) / r.attempts : 0.0},
          {"seal_failures", r.seal_failures},
          {"lost_in_transit", r.lost_in_transit},
          {"pick_refusals", r.pick_refusals},
          {"grasps_rejected", r.grasps_rejected},
          {"tilted_grasps", r.tilted_grasps},
          {"robot_faults", r.robot_faults},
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

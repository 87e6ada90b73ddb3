// binpick detect: perception on a saved scan folder (profiles.bin, poses.csv, scan.json), with or
// without the twin in the build.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>

#include "clear_output.hpp"
#include "commands.hpp"
#include "scan_folder.hpp"

namespace binpick::control::internal {

namespace {

nlohmann::json DetectionsJson(const perception::DetectResult& r) {
  nlohmann::json list = nlohmann::json::array();
  for (const perception::Detection& d : r.detections) {
    const Eigen::Vector3d c = d.centre_Base * 1e3;
    const Eigen::Vector3d g = d.grasp_Base * 1e3;
    list.push_back({{"rank", d.rank},
                    {"position_mm", {c.x(), c.y(), c.z()}},
                    {"axis", {d.axis_Base.x(), d.axis_Base.y(), d.axis_Base.z()}},
                    {"class", std::string(perception::ToString(d.posture))},
                    {"seen", d.seen == perception::SurfaceKind::kEnd    ? "end"
                             : d.seen == perception::SurfaceKind::kSide ? "side"
                                                                        : "end and side"},
                    {"grasp_mm", {g.x(), g.y(), g.z()}},
                    {"approach", {d.approach_Base.x(), d.approach_Base.y(), d.approach_Base.z()}},
                    {"top_mm", d.top_m * 1e3},
                    {"fit_rms_mm", d.fit_rms_m * 1e3},
                    {"coverage", d.coverage},
                    {"confidence", d.confidence}});
  }
  return {{"frame", "robot base; axis is the pellet's axis, either end"},
          {"detections", list},
          {"regions", r.regions},
          {"latency_ms", r.latency_s * 1e3},
          {"empty_reason", r.empty_reason}};
}

struct DetectOptions {
  std::string config;
  std::string in;
};

int Detect(CliContext& ctx, const DetectOptions& o) {
  const hw::CellConfig cfg = hw::LoadCellConfig(o.config);
  const std::filesystem::path dir(o.in);
  if (!std::filesystem::is_directory(dir))
    throw Error("--in " + dir.string() + ": not a folder (a binpick scan folder is wanted)");
  // What an earlier run wrote goes first: a failure must not leave it to pass for this run's.
  hw::OutputSet outputs(dir, {"detections.json", "detections.png"});
  try {
    const ScanFolder scan = LoadScanFolder(dir, cfg);
    for (const std::string& w : scan.warnings) ctx.err << "warning: " << w << "\n";
    const perception::DetectResult r = perception::Detect(scan.cloud, cfg.boat, cfg.pellet);
    WriteText(outputs.Stage("detections.json"), DetectionsJson(r).dump(2) + "\n");
    WriteDetectionPng(scan.cloud, r, cfg, outputs.Stage("detections.png"));
    outputs.Commit();
    char line[200];
    std::snprintf(line, sizeof line,
                  "%zu pellets detected in %.1f ms (%d regions; %zu points from %zu profiles)\n",
                  r.detections.size(), r.latency_s * 1e3, r.regions, scan.cloud.Size(),
                  scan.stats.profiles_used);
    ctx.out << line;
    if (r.detections.empty()) ctx.out << "the boat is empty: " << r.empty_reason << "\n";
  } catch (const Error& e) {
    throw Error(std::string(e.what()) + "\nnothing written to " + dir.string() +
                " (an earlier run's detections.json and detections.png are removed)");
  }
  ctx.out << "wrote " << outputs.Final("detections.json").string() << ", "
          << outputs.Final("detections.png").string() << "\n";
  return kExitOk;
}

}  // namespace

void AddDetectCommand(CLI::App& app, CliContext& ctx) {
  auto d = std::make_shared<DetectOptions>();
  CLI::App* detect = app.add_subcommand(
      "detect",
      "Run perception on a saved scan (a binpick scan folder); write detections.json and "
      "detections.png");
  d->config = hw::DefaultConfigPath().string();
  detect->add_option("--config", d->config, "cell configuration")->capture_default_str();
  detect->add_option("--in", d->in, "the scan's folder")->required();
  detect->callback(Guarded(ctx, [&ctx, d] { return Detect(ctx, *d); }));
}

}  // namespace binpick::control::internal

// binpick scan: one camera image and one laser sweep of the boat on the twin, with everything a
// scan produces written out: the image, the raw profiles with their stamps, the robot's pose
// stream, the cloud assembled in the base frame (PLY and PCD, mm), a height map picture, and
// the ground truth of the pile.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <ostream>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/png.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_camera.hpp>
#include <binpick/twin/sim_robot.hpp>
#include <binpick/twin/sim_scanner.hpp>

#include "commands.hpp"
#include "twin_output.hpp"
#include "twin_scan.hpp"

namespace binpick::control::internal {

namespace {

struct ScanOptions : PileArgs {
  double latency_ms = 0.0;
  std::string out;
};

int Scan(CliContext& ctx, const ScanOptions& o) {
  const hw::CellConfig cfg = hw::LoadCellConfig(o.config);
  // Every file of a scan, written together at the end or not at all; an earlier scan's go first.
  hw::OutputSet outputs(o.out, {"image.png", "profiles.bin", "poses.csv", "cloud.ply", "cloud.pcd",
                                "heightmap.png", "ground_truth.json", "scan.json"});
  const auto start = std::chrono::steady_clock::now();

  twin::CellWorld world = MakePile(cfg, o, ctx.err);
  ctx.err << "pile of " << o.pellets << " settled in " << world.SettleTime() << " s simulated\n";

  const TwinScan scan = RunTwinScan(cfg, world, {o.latency_ms, o.seed}, &ctx.err);
  const std::vector<hw::Profile>& profiles = scan.sweep.profiles;
  const std::vector<hw::ScanCommand>& plan = scan.plan;
  const auto& windows = scan.sweep.windows;
  const hw::PoseHistory& poses = scan.sweep.poses;
  const perception::Cloud& cloud = scan.sweep.cloud;
  const perception::AssemblyStats& stats = scan.sweep.stats;
  const hw::Image& image = scan.image;
  const hw::KukaPose camera_pose = hw::ToKuka(scan.X_BaseCamera);
  const int lanes = static_cast<int>(plan.size());
  hw::WriteGreyPng(image, outputs.Stage("image.png"));
  perception::WriteProfiles(profiles, outputs.Stage("profiles.bin"));
  perception::WritePosesCsv(poses, outputs.Stage("poses.csv"));
  perception::WritePly(cloud, outputs.Stage("cloud.ply"));
  perception::WritePcd(cloud, outputs.Stage("cloud.pcd"));
  WriteHeightmapPng(cloud, cfg.boat, outputs.Stage("heightmap.png"), 0.045);
  const std::vector<twin::PelletTruth> truths = world.Truth();
  WriteText(outputs.Stage("ground_truth.json"),
            TruthJson(world, truths, cfg, o.seed, o.pellets, o.layers).dump(2) + "\n");

  nlohmann::json lanes_json = nlohmann::json::array();
  for (std::size_t i = 0; i < plan.size(); ++i) {
    const hw::KukaPose k = hw::ToKuka(plan[i].X_BaseTcp_start);
    lanes_json.push_back({{"start_tcp_mm_deg", {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg}},
                          {"length_mm", plan[i].length_m * 1e3},
                          {"speed_mm_s", plan[i].speed_mps * 1e3},
                          {"sweep_begin_ns", windows[i].first.count()},
                          {"sweep_end_ns", windows[i].second.count()}});
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const nlohmann::json summary = {
      {"config", cfg.source.string()},
      {"seed", o.seed},
      {"image",
       {{"file", "image.png"},
        {"stamp_ns", image.stamp.count()},
        {"width_px", image.width},
        {"height_px", image.height},
        {"X_BaseCamera_mm_deg",
         {camera_pose.x_mm, camera_pose.y_mm, camera_pose.z_mm, camera_pose.a_deg,
          camera_pose.b_deg, camera_pose.c_deg}}}},
      {"scanner",
       {{"model", scan.scanner.model},
        {"points_per_profile", scan.scanner.points_per_profile},
        {"profile_rate_hz", scan.scanner.profile_rate_hz},
        {"range_mm", {scan.scanner.range_min_m * 1e3, scan.scanner.range_max_m * 1e3}},
        {"latency_ms", o.latency_ms},
        {"calibrated_time_offset_ms",
         std::chrono::duration<double, std::milli>(cfg.calibration.scanner_time_offset).count()}}},
      {"lanes", lanes_json},
      {"profiles", profiles.size()},
      {"profiles_lost", scan.sweep.lost_profiles},
      {"profiles_assembled", stats.profiles_used},
      {"profiles_without_pose", stats.profiles_without_pose},
      {"profiles_out_of_order", stats.profiles_out_of_order},
      {"profile_counter_gaps", stats.counter_gaps},
      {"cloud_points", cloud.Size()},
      {"poses", poses.Size()},
      {"simulated_s", world.Time()},
      {"wall_s", wall_s},
      {"files",
       {"image.png", "profiles.bin", "poses.csv", "cloud.ply", "cloud.pcd", "heightmap.png",
        "ground_truth.json"}},
  };
  WriteText(outputs.Stage("scan.json"), summary.dump(2) + "\n");

  char line[300];
  std::snprintf(
      line, sizeof line,
      "scan of %d pellets, seed %llu: %d lanes, %zu profiles (%zu on the sweeps assembled, "
      "%zu without a pose, %llu lost), %zu points, %zu poses; %.1f s simulated, %.1f s "
      "wall\n",
      o.pellets, static_cast<unsigned long long>(o.seed), lanes, profiles.size(),
      stats.profiles_used, stats.profiles_without_pose,
      static_cast<unsigned long long>(scan.sweep.lost_profiles), cloud.Size(), poses.Size(),
      world.Time(), wall_s);
  outputs.Commit();
  ctx.out << line << "wrote " << outputs.Final("image.png").string()
          << ", profiles.bin, poses.csv, "
          << "cloud.ply, cloud.pcd, heightmap.png, ground_truth.json, scan.json\n";
  return kExitOk;
}

}  // namespace

void AddScanCommand(CLI::App& app, CliContext& ctx) {
  auto o = std::make_shared<ScanOptions>();
  CLI::App* scan = app.add_subcommand(
      "scan",
      "On the twin: a pile, one camera image from the camera home pose and one laser sweep of "
      "the boat; write the image (PNG), raw profiles, pose stream, cloud (PLY, PCD; mm), a "
      "height map (PNG) and the ground truth");
  AddPileOptions(*scan, *o, "seed of the pile and of the sensors' noise");
  scan->add_option("--latency-ms", o->latency_ms,
                   "the twin scanner's clock ahead of the robot's pose clock, ms (what "
                   "calibration.scanner_time_offset_ms should then say)")
      ->check(CLI::Range(-100.0, 100.0))
      ->capture_default_str();
  scan->add_option("--out", o->out, "output folder")->required();
  scan->callback(Guarded(ctx, [&ctx, o] { return Scan(ctx, *o); }));
}

}  // namespace binpick::control::internal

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

#include <lodepng.h>
#include <nlohmann/json.hpp>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_camera.hpp>
#include <binpick/twin/sim_robot.hpp>
#include <binpick/twin/sim_scanner.hpp>

#include "commands.hpp"
#include "twin_output.hpp"

namespace binpick::control::internal {

namespace {

struct ScanOptions : PileArgs {
  double latency_ms = 0.0;
  std::string out;
};

// The sweep of the boat: parallel lanes along the boat's x, each a linear move of the scanner at
// the configured scan speed, the boat floor `standoff` from the scanner, the laser line across
// the boat; lanes close enough that their lines overlap at `top` above the floor. The tool points
// down as at the camera home pose, turned with the boat.
std::vector<hw::ScanCommand> PlanBoatScan(const hw::CellConfig& cfg,
                                          const twin::LaserOptions& laser, double standoff_m,
                                          double top_m) {
  const hw::BoatConfig& boat = cfg.boat;
  const double z = standoff_m - top_m;  // sensor distance to the pile's top
  const double t = (z - laser.range_near_m) / (laser.range_far_m - laser.range_near_m);
  const double line_at_top = laser.width_near_m + t * (laser.width_far_m - laser.width_near_m);
  const double spacing = 0.85 * line_at_top;
  const int lanes = std::max(1, static_cast<int>(std::ceil(boat.interior_width_m / spacing)));
  // The tool's orientation at the camera home pose, and where the scanner then is from the TCP.
  const Eigen::Matrix3d R_BaseTcp = cfg.robot.X_BaseTcp_camera_home.linear();
  const hw::Pose X_TcpScanner =
      cfg.calibration.X_FlangeTcp.inverse() * cfg.calibration.X_FlangeScanner;
  std::vector<hw::ScanCommand> plan;
  const double margin = 0.01;  // m beyond the interior at both ends
  for (int i = 0; i < lanes; ++i) {
    const double y = (i - 0.5 * (lanes - 1)) * spacing;
    const Eigen::Vector3d p_BaseScanner =
        boat.X_BaseBoat * Eigen::Vector3d(-0.5 * boat.interior_length_m - margin, y, standoff_m);
    const hw::Pose X_BaseScanner = hw::MakePose(p_BaseScanner, R_BaseTcp * X_TcpScanner.linear());
    hw::ScanCommand lane;
    lane.X_BaseTcp_start = X_BaseScanner * X_TcpScanner.inverse();
    lane.length_m = boat.interior_length_m + 2 * margin;
    lane.speed_mps = cfg.robot.speeds.scan_speed_mps;
    plan.push_back(lane);
  }
  return plan;
}

// Heights above the boat floor, max per cell, as a colour picture: blue low to red high, black
// where the scan saw nothing.
void WriteHeightmapPng(const perception::Cloud& cloud, const hw::BoatConfig& boat,
                       const std::filesystem::path& file, double max_height_m) {
  constexpr double kPixel = 0.0005;  // m
  const double margin = 0.01;
  const int w = static_cast<int>((boat.interior_length_m + 2 * margin) / kPixel);
  const int h = static_cast<int>((boat.interior_width_m + 2 * margin) / kPixel);
  std::vector<float> height(static_cast<std::size_t>(w) * static_cast<std::size_t>(h),
                            -std::numeric_limits<float>::infinity());
  const hw::Pose X_BoatBase = boat.X_BaseBoat.inverse();
  for (const Eigen::Vector3f& p : cloud.points_m) {
    const Eigen::Vector3d q = X_BoatBase * p.cast<double>();
    const int u = static_cast<int>((q.x() + 0.5 * boat.interior_length_m + margin) / kPixel);
    // Image rows top to bottom = boat +y to -y (a plan view with x to the right).
    const int v = static_cast<int>((0.5 * boat.interior_width_m + margin - q.y()) / kPixel);
    if (u < 0 || v < 0 || u >= w || v >= h) continue;
    float& cell = height[static_cast<std::size_t>(v) * static_cast<std::size_t>(w) +
                         static_cast<std::size_t>(u)];
    cell = std::max(cell, static_cast<float>(q.z()));
  }
  std::vector<unsigned char> rgb(height.size() * 3, 0);
  for (std::size_t i = 0; i < height.size(); ++i) {
    if (!std::isfinite(height[i])) continue;
    const double s = std::clamp(static_cast<double>(height[i]) / max_height_m, 0.0, 1.0);
    // Blue - cyan - green - yellow - red.
    const double r = std::clamp(4.0 * s - 2.0, 0.0, 1.0);
    const double g = s < 0.75 ? std::clamp(4.0 * s, 0.0, 1.0) : std::clamp(4.0 - 4.0 * s, 0.0, 1.0);
    const double b = std::clamp(2.0 - 4.0 * s, 0.0, 1.0);
    rgb[3 * i] = static_cast<unsigned char>(255 * r);
    rgb[3 * i + 1] = static_cast<unsigned char>(255 * g);
    rgb[3 * i + 2] = static_cast<unsigned char>(255 * b);
  }
  const unsigned error = lodepng_encode24_file(file.c_str(), rgb.data(), static_cast<unsigned>(w),
                                               static_cast<unsigned>(h));
  if (error) throw Error("cannot write " + file.string() + ": " + lodepng_error_text(error));
}

int Scan(CliContext& ctx, const ScanOptions& o) {
  const hw::CellConfig cfg = hw::LoadCellConfig(o.config);
  const std::filesystem::path out = PrepareOutputFolder(o.out);
  const auto start = std::chrono::steady_clock::now();

  twin::CellWorld world = MakePile(cfg, o, ctx.err);
  ctx.err << "pile of " << o.pellets << " settled in " << world.SettleTime() << " s simulated\n";

  twin::SimulatedRobot robot(cfg, world);
  twin::LaserOptions laser = twin::LaserOptions::ForModel(cfg.scanner.model);
  laser.latency_s = o.latency_ms * 1e-3;
  laser.seed = o.seed;
  twin::SimulatedScanner scanner(cfg, world, robot, laser);
  twin::CameraOptions camera_options;
  camera_options.seed = o.seed;
  twin::SimulatedCamera camera(cfg, world, camera_options);

  // Progress while the robot moves: a line per simulated second.
  int lane = 0;
  int lanes = 0;
  double next_report_s = 0.0;
  robot.AddCycleObserver([&](const hw::RobotState& s) {
    const double t = hw::ToSeconds(s.stamp);
    if (lane == 0 || t < next_report_s) return;
    next_report_s = t + 1.0;
    char line[160];
    const Eigen::Vector3d p = s.X_BaseTcp.translation() * 1e3;
    std::snprintf(line, sizeof line,
                  "sweeping lane %d/%d: TCP at X %.0f Y %.0f Z %.0f mm, %llu profiles\n", lane,
                  lanes, p.x(), p.y(), p.z(),
                  static_cast<unsigned long long>(scanner.Stats().profiles));
    ctx.err << line << std::flush;
  });
  for (hw::Device* d : std::initializer_list<hw::Device*>{&robot, &scanner, &camera}) {
    d->Configure();
    d->Activate();
  }
  const std::chrono::milliseconds timeout(120000);

  // The image, from the camera home pose.
  const hw::CommandResult home =
      robot.Execute(hw::CameraPoseCommand{cfg.robot.X_BaseTcp_camera_home}, timeout);
  if (!home.Ok()) throw Error("robot to the camera home pose: " + home.detail);
  const hw::Image image = camera.Grab(std::chrono::milliseconds(2000));
  const hw::KukaPose camera_pose = hw::ToKuka(camera.X_BaseCamera());
  const unsigned png_error = lodepng_encode_file((out / "image.png").c_str(), image.pixels.data(),
                                                 static_cast<unsigned>(image.width),
                                                 static_cast<unsigned>(image.height), LCT_GREY, 8);
  if (png_error)
    throw Error("cannot write image.png: " + std::string(lodepng_error_text(png_error)));
  ctx.err << "image: " << image.width << " x " << image.height << " px\n";

  // The sweep: every lane a scan command; the profiles of each lane's linear part are assembled.
  const double standoff = laser.range_far_m - 0.003;
  const std::vector<hw::ScanCommand> plan = PlanBoatScan(cfg, laser, standoff, 0.045);
  lanes = static_cast<int>(plan.size());
  std::vector<hw::Profile> profiles;
  std::vector<std::pair<hw::Timestamp, hw::Timestamp>> windows;
  // The robot keeps its poses for a bounded time (robot.pose_history_s): they are collected after
  // every lane, as the profiles are.
  hw::PoseHistory poses(0, std::chrono::milliseconds(100));
  hw::Timestamp collected = robot.LatestState().stamp;
  auto collect_poses = [&] {
    const hw::Timestamp now = robot.LatestState().stamp;
    const hw::PoseHistory recent = robot.PosesBetween(collected, now);
    for (std::size_t i = 0; i < recent.Size(); ++i) {
      if (poses.Empty() || recent.Sample(i).stamp > poses.End()) poses.Append(recent.Sample(i));
    }
    collected = now;
  };
  scanner.StartAcquisition();
  for (const hw::ScanCommand& command : plan) {
    ++lane;
    const hw::CommandResult r = robot.Execute(command, timeout);
    if (!r.Ok()) throw Error("scan lane " + std::to_string(lane) + ": " + r.detail);
    windows.emplace_back(r.acknowledged, r.done);
    collect_poses();
    for (std::vector<hw::Profile> batch;
         !(batch = scanner.Read(4096, std::chrono::milliseconds(0))).empty();) {
      profiles.insert(profiles.end(), std::make_move_iterator(batch.begin()),
                      std::make_move_iterator(batch.end()));
    }
  }
  scanner.StopAcquisition();
  lane = 0;

  perception::AssemblyStats stats;
  const perception::Cloud cloud =
      perception::AssembleCloud(profiles, poses, cfg.calibration, windows, &stats);
  perception::WriteProfiles(profiles, out / "profiles.bin");
  perception::WritePosesCsv(poses, out / "poses.csv");
  perception::WritePly(cloud, out / "cloud.ply");
  perception::WritePcd(cloud, out / "cloud.pcd");
  WriteHeightmapPng(cloud, cfg.boat, out / "heightmap.png", 0.045);
  const std::vector<twin::PelletTruth> truths = world.Truth();
  WriteText(out / "ground_truth.json",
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
       {{"model", scanner.Info().model},
        {"points_per_profile", scanner.Info().points_per_profile},
        {"profile_rate_hz", scanner.Info().profile_rate_hz},
        {"range_mm", {laser.range_near_m * 1e3, laser.range_far_m * 1e3}},
        {"latency_ms", o.latency_ms},
        {"calibrated_time_offset_ms",
         std::chrono::duration<double, std::milli>(cfg.calibration.scanner_time_offset).count()}}},
      {"lanes", lanes_json},
      {"profiles", profiles.size()},
      {"profiles_lost", scanner.Stats().lost_profiles},
      {"profiles_assembled", stats.profiles_used},
      {"profiles_without_pose", stats.profiles_without_pose},
      {"cloud_points", cloud.Size()},
      {"poses", poses.Size()},
      {"simulated_s", world.Time()},
      {"wall_s", wall_s},
      {"files",
       {"image.png", "profiles.bin", "poses.csv", "cloud.ply", "cloud.pcd", "heightmap.png",
        "ground_truth.json"}},
  };
  WriteText(out / "scan.json", summary.dump(2) + "\n");

  char line[300];
  std::snprintf(
      line, sizeof line,
      "scan of %d pellets, seed %llu: %d lanes, %zu profiles (%zu on the sweeps assembled, "
      "%zu without a pose, %llu lost), %zu points, %zu poses; %.1f s simulated, %.1f s "
      "wall\n",
      o.pellets, static_cast<unsigned long long>(o.seed), lanes, profiles.size(),
      stats.profiles_used, stats.profiles_without_pose,
      static_cast<unsigned long long>(scanner.Stats().lost_profiles), cloud.Size(), poses.Size(),
      world.Time(), wall_s);
  ctx.out << line << "wrote " << (out / "image.png").string() << ", profiles.bin, poses.csv, "
          << "cloud.ply, cloud.pcd, heightmap.png, ground_truth.json, scan.json\n";
  for (hw::Device* d : std::initializer_list<hw::Device*>{&camera, &scanner, &robot}) {
    d->Deactivate();
    d->Cleanup();
  }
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

#include "twin_scan.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include <binpick/hw/errors.hpp>
#include <binpick/twin/sim_camera.hpp>
#include <binpick/twin/sim_robot.hpp>

namespace binpick::control::internal {

// The sweep of the boat: parallel lanes along the boat's x, each a linear move of the scanner at
// the configured scan speed, the boat floor `standoff` from the scanner, the laser line across
// the boat; lanes close enough that their lines overlap at `top` above the floor. The tool points
// down as at the camera home pose. The scan command sweeps along the base's x (as the KRL
// program's relative move does): a boat turned on the table is refused, not scanned askew.
std::vector<hw::ScanCommand> PlanBoatScan(const hw::CellConfig& cfg,
                                          const twin::LaserOptions& laser, double standoff_m,
                                          double top_m) {
  const hw::BoatConfig& boat = cfg.boat;
  const double z = standoff_m - top_m;  // sensor distance to the pile's top
  if (!(z >= laser.range_near_m && standoff_m <= laser.range_far_m)) {
    throw Error("scan plan: the boat floor at " + std::to_string(standoff_m * 1e3) +
                " mm and the pile's top at " + std::to_string(z * 1e3) +
                " mm from the scanner must both lie in its measuring range");
  }
  const Eigen::Vector3d boat_x = boat.X_BaseBoat.linear().col(0);
  if (std::abs(boat_x.x()) < std::cos(hw::DegToRad(1.0))) {
    throw Error("scan plan: the boat's length is turned " +
                std::to_string(hw::RadToDeg(std::acos(std::min(1.0, std::abs(boat_x.x()))))) +
                " deg from the robot base's x; the scan sweeps along the base's x");
  }
  // Start at the boat's end with the lower base x, whichever way round the boat lies.
  const double start_x = boat_x.x() > 0 ? -1.0 : 1.0;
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
        boat.X_BaseBoat *
        Eigen::Vector3d(start_x * (0.5 * boat.interior_length_m + margin), y, standoff_m);
    const hw::Pose X_BaseScanner = hw::MakePose(p_BaseScanner, R_BaseTcp * X_TcpScanner.linear());
    hw::ScanCommand lane;
    lane.X_BaseTcp_start = X_BaseScanner * X_TcpScanner.inverse();
    lane.length_m = boat.interior_length_m + 2 * margin;
    lane.speed_mps = cfg.robot.speeds.scan_speed_mps;
    plan.push_back(lane);
  }
  return plan;
}

TwinScan RunTwinScan(const hw::CellConfig& cfg, twin::CellWorld& world, const TwinScanOptions& o,
                     std::ostream* err) {
  TwinScan scan;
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
    if (err) *err << line << std::flush;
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
  scan.image = camera.Grab(std::chrono::milliseconds(2000));
  scan.X_BaseCamera = camera.X_BaseCamera();
  if (err) *err << "image: " << scan.image.width << " x " << scan.image.height << " px\n";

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

  scan.profiles = std::move(profiles);
  scan.windows = std::move(windows);
  scan.poses = std::move(poses);
  scan.plan = plan;
  scan.cloud = perception::AssembleCloud(scan.profiles, scan.poses, cfg.calibration, scan.windows,
                                         &scan.stats);
  scan.lost_profiles = scanner.Stats().lost_profiles;
  scan.scanner = scanner.Info();
  for (hw::Device* d : std::initializer_list<hw::Device*>{&camera, &scanner, &robot}) {
    d->Deactivate();
    d->Cleanup();
  }
  return scan;
}

}  // namespace binpick::control::internal

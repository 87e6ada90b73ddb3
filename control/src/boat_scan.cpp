#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <binpick/control/boat_scan.hpp>
#include <binpick/hw/errors.hpp>

namespace binpick::control {

std::vector<hw::ScanCommand> PlanBoatScan(const hw::CellConfig& cfg, const hw::ScannerInfo& laser,
                                          double standoff_m, double top_m) {
  const hw::BoatConfig& boat = cfg.boat;
  const double z = standoff_m - top_m;  // sensor distance to the pile's top
  if (!(z >= laser.range_min_m && standoff_m <= laser.range_max_m)) {
    throw Error("scan plan: the boat floor at " + std::to_string(standoff_m * 1e3) +
                " mm and the pile's top at " + std::to_string(z * 1e3) +
                " mm from the scanner must both lie in its measuring range");
  }
  if (!(laser.line_width_near_m > 0) || !(laser.line_width_far_m > 0)) {
    throw Error("scan plan: the scanner reports no laser line width");
  }
  const Eigen::Vector3d boat_x = boat.X_BaseBoat.linear().col(0);
  if (std::abs(boat_x.x()) < std::cos(hw::DegToRad(1.0))) {
    throw Error("scan plan: the boat's length is turned " +
                std::to_string(hw::RadToDeg(std::acos(std::min(1.0, std::abs(boat_x.x()))))) +
                " deg from the robot base's x; the scan sweeps along the base's x");
  }
  // Start at the boat's end with the lower base x, whichever way round the boat lies.
  const double start_x = boat_x.x() > 0 ? -1.0 : 1.0;
  const double t = (z - laser.range_min_m) / (laser.range_max_m - laser.range_min_m);
  const double line_at_top =
      laser.line_width_near_m + t * (laser.line_width_far_m - laser.line_width_near_m);
  const double spacing = 0.85 * line_at_top;
  const int lanes = std::max(1, static_cast<int>(std::ceil(boat.interior_width_m / spacing)));
  // The tool's orientation at the camera home pose, and where the scanner then is from the TCP.
  const Eigen::Matrix3d R_BaseTcp = cfg.robot.X_BaseTcp_camera_home.linear();
  const hw::Pose X_TcpScanner =
      cfg.calibration.X_FlangeTcp.inverse() * cfg.calibration.X_FlangeScanner;
  std::vector<hw::ScanCommand> plan;
  const double margin = 0.01;  // m beyond the interior at both ends
  // The cup's tip sweeps with the scanner: where it passes over the walls (or inside them) it
  // must clear their top, or the sweep drives it into them. A boat too deep for the scanner's
  // range at this tool is refused here, before anything moves.
  const double reach_y =
      0.5 * boat.interior_width_m + boat.wall_thickness_m + 0.5 * cfg.gripper.cup_diameter_m;
  auto check_cup = [&](const hw::ScanCommand& lane) {
    const Eigen::Vector3d tip_Boat = boat.X_BaseBoat.inverse() * lane.X_BaseTcp_start.translation();
    constexpr double kCupClearance = 0.003;
    if (std::abs(tip_Boat.y()) <= reach_y && tip_Boat.z() < boat.wall_height_m + kCupClearance) {
      char text[300];
      std::snprintf(text, sizeof text,
                    "scan plan: sweeping with the floor %.1f mm from the scanner, the cup's tip "
                    "passes %.1f mm above the floor, where the boat's walls stand %.1f mm high "
                    "(%.0f mm of clearance needed): this boat is too deep for the scanner's range "
                    "with this tool",
                    standoff_m * 1e3, tip_Boat.z() * 1e3, boat.wall_height_m * 1e3,
                    kCupClearance * 1e3);
      throw Error(text);
    }
  };
  for (int i = 0; i < lanes; ++i) {
    const double y = (i - 0.5 * (lanes - 1)) * spacing;
    // Serpentine: every other lane sweeps back, from where the one before ended.
    const double from = (i % 2 == 0 ? start_x : -start_x) * (0.5 * boat.interior_length_m + margin);
    const Eigen::Vector3d p_BaseScanner = boat.X_BaseBoat * Eigen::Vector3d(from, y, standoff_m);
    const hw::Pose X_BaseScanner = hw::MakePose(p_BaseScanner, R_BaseTcp * X_TcpScanner.linear());
    hw::ScanCommand lane;
    lane.X_BaseTcp_start = X_BaseScanner * X_TcpScanner.inverse();
    lane.length_m = (i % 2 == 0 ? 1.0 : -1.0) * (boat.interior_length_m + 2 * margin);
    lane.speed_mps = cfg.robot.speeds.scan_speed_mps;
    check_cup(lane);
    plan.push_back(lane);
  }
  // The triangulation shadow: the receiver sits beside the laser, on the sensor's +y side
  // (scanCONTROL), and sees the floor next to the wall on that side only from beyond the wall's
  // shadow, about the wall's height times tan(the triangulation angle) wide. That strip is swept
  // again with the tool turned half a turn about the vertical, the receiver then on the far side.
  const Eigen::Vector3d receiver_Base = R_BaseTcp * X_TcpScanner.linear().col(1);
  const double toward = receiver_Base.dot(boat_x) > 0 ? 1.0 : -1.0;  // the shadowed end, boat x
  const double strip = 0.5 * boat.wall_height_m + 0.01;
  const Eigen::Matrix3d R_turned =
      Eigen::AngleAxisd(hw::kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R_BaseTcp;
  for (int i = 0; i < lanes; ++i) {
    const double y = (i - 0.5 * (lanes - 1)) * spacing;
    const double wall_x = toward * (0.5 * boat.interior_length_m + margin);
    const double inner_x = toward * (0.5 * boat.interior_length_m - strip);
    // Alternately from the wall inwards and back, from where the last one ended.
    const double from = i % 2 == 0 ? wall_x : inner_x;
    const double to = i % 2 == 0 ? inner_x : wall_x;
    const Eigen::Vector3d p_BaseScanner = boat.X_BaseBoat * Eigen::Vector3d(from, y, standoff_m);
    const hw::Pose X_BaseScanner = hw::MakePose(p_BaseScanner, R_turned * X_TcpScanner.linear());
    hw::ScanCommand lane;
    lane.X_BaseTcp_start = X_BaseScanner * X_TcpScanner.inverse();
    lane.length_m = (boat.X_BaseBoat.linear() * Eigen::Vector3d(to - from, 0, 0)).x();
    lane.speed_mps = cfg.robot.speeds.scan_speed_mps;
    check_cup(lane);
    plan.push_back(lane);
  }
  return plan;
}

std::vector<hw::ScanCommand> DefaultBoatScan(const hw::CellConfig& config,
                                             const hw::ScannerInfo& scanner) {
  return PlanBoatScan(config, scanner, scanner.range_max_m - 0.003, 0.045);
}

hw::BoatConfig MouthRegion(const hw::CellConfig& cfg, const Eigen::Vector3d& mouth_Base) {
  const double half_diagonal =
      0.5 * std::hypot(cfg.pellet.diameter_m, cfg.pellet.length_m);  // a pellet's reach
  hw::BoatConfig region;
  region.X_BaseBoat = hw::MakePose(mouth_Base, Eigen::Matrix3d::Identity());
  region.interior_length_m = cfg.tube.inner_diameter_m + 4 * half_diagonal + 0.01;
  region.interior_width_m = region.interior_length_m;
  region.wall_height_m = 0.0;  // nothing stands round the mouth
  region.wall_thickness_m = 0.0;
  return region;
}

std::vector<hw::ScanCommand> PlanMouthScan(const hw::CellConfig& cfg, const hw::ScannerInfo& laser,
                                           const Eigen::Vector3d& mouth_Base) {
  hw::CellConfig around = cfg;
  around.boat = MouthRegion(cfg, mouth_Base);
  const double top = std::hypot(cfg.pellet.diameter_m, cfg.pellet.length_m) + 0.005;
  return PlanBoatScan(around, laser, laser.range_max_m - 0.003, top);
}

BoatScan ScanBoat(hw::Robot& robot, hw::ProfileScanner& scanner, const hw::CellConfig& cfg,
                  const std::vector<hw::ScanCommand>& plan, std::chrono::milliseconds timeout,
                  const ScanProgress& progress) {
  BoatScan scan;
  // The robot keeps its poses for a bounded time (robot.pose_history_s): they are collected after
  // every lane, as the profiles are.
  hw::Timestamp collected = robot.LatestState().stamp;
  auto collect_poses = [&] {
    const hw::Timestamp now = robot.LatestState().stamp;
    const hw::PoseHistory recent = robot.PosesBetween(collected, now);
    for (std::size_t i = 0; i < recent.Size(); ++i) {
      if (scan.poses.Empty() || recent.Sample(i).stamp > scan.poses.End())
        scan.poses.Append(recent.Sample(i));
    }
    collected = now;
  };
  auto drain = [&] {
    for (std::vector<hw::Profile> batch;
         !(batch = scanner.Read(4096, std::chrono::milliseconds(0))).empty();) {
      scan.profiles.insert(scan.profiles.end(), std::make_move_iterator(batch.begin()),
                           std::make_move_iterator(batch.end()));
    }
  };
  const std::uint64_t lost_before = scanner.Stats().lost_profiles;
  const hw::ScannerInfo info = scanner.Info();
  scanner.StartAcquisition();
  int lane = 0;
  for (const hw::ScanCommand& command : plan) {
    ++lane;
    const hw::CommandResult r = robot.Execute(command, timeout);
    if (!r.Ok()) {
      scanner.StopAcquisition();
      throw Error("scan lane " + std::to_string(lane) + " of " + std::to_string(plan.size()) +
                  ": " + std::string(hw::ToString(r.status)) + ": " + r.detail);
    }
    scan.windows.emplace_back(r.acknowledged, r.done);
    collect_poses();
    const std::size_t before = scan.profiles.size();
    drain();
    // A scanner that stops streaming mid-sweep leaves a lane without its profiles: the boat
    // would look emptier than it is. A lane must bring at least a quarter of what its duration
    // and the profile rate promise.
    const double sweep_s = std::chrono::duration<double>(r.done - r.acknowledged).count();
    const double promised = sweep_s * info.profile_rate_hz;
    const std::size_t got = scan.profiles.size() - before;
    if (promised >= 8 && static_cast<double>(got) < 0.25 * promised) {
      scanner.StopAcquisition();
      char text[200];
      std::snprintf(text, sizeof text,
                    "scan lane %d of %zu: the scanner delivered %zu profiles during the %.2f s "
                    "sweep, %.0f promised at %.0f Hz: it stopped streaming",
                    lane, plan.size(), got, sweep_s, promised, info.profile_rate_hz);
      throw Error(text);
    }
    if (progress) progress(lane, static_cast<int>(plan.size()), scan.profiles.size());
  }
  scanner.StopAcquisition();
  drain();
  scan.cloud = perception::AssembleCloud(scan.profiles, scan.poses, cfg.calibration, scan.windows,
                                         &scan.stats);
  scan.lost_profiles = scanner.Stats().lost_profiles - lost_before;
  return scan;
}

EmptinessCheck CheckEmpty(const perception::Cloud& cloud, const hw::BoatConfig& boat,
                          double floor_noise_m, double min_area_m2) {
  EmptinessCheck check;
  const double pixel = 0.001;
  const perception::PlanView view = perception::MakePlanView(cloud, boat, pixel, 0.0);
  const double wall_band = 0.003;  // m next to each wall: the walls' own returns
  int seen = 0;
  int cells = 0;
  int occupied = 0;
  for (int r = 0; r < view.height; ++r) {
    for (int c = 0; c < view.width; ++c) {
      const double x = view.x0_m + (c + 0.5) * pixel;
      const double y = view.y0_m - (r + 0.5) * pixel;
      if (std::abs(x) > boat.interior_length_m / 2 - wall_band ||
          std::abs(y) > boat.interior_width_m / 2 - wall_band)
        continue;
      ++cells;
      const float h = view.height_m[static_cast<std::size_t>(r * view.width + c)];
      if (!std::isfinite(h)) continue;
      ++seen;
      if (h > floor_noise_m) {
        ++occupied;
        check.highest_m = std::max(check.highest_m, static_cast<double>(h));
      }
    }
  }
  check.occupied_area_m2 = occupied * pixel * pixel;
  check.seen_fraction = cells > 0 ? static_cast<double>(seen) / cells : 0.0;
  check.empty = check.occupied_area_m2 <= min_area_m2 && check.seen_fraction >= 0.8;
  return check;
}

}  // namespace binpick::control

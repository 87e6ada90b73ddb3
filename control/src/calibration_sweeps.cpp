// The calibration session's laser sweeps: planned, recorded, loaded, solved (scanner, time offset).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <ostream>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/boat_scan.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/numbers.hpp>
#include <binpick/hw/png.hpp>
#include <binpick/perception/calibration.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/image.hpp>

#include "calibration_common.hpp"
#include "calibration_session.hpp"
#include "clear_output.hpp"
#include "config_edit.hpp"
#include "json_numbers.hpp"

namespace binpick::control::internal {

using Kind = CalibrationKind;
using namespace calibration;

namespace {

// ---- Sweeps -----------------------------------------------------------------------------------

// The sweeps over the sphere: the laser line across the sweep, the sensor turned about the
// vertical (-40 to 40 deg), tilted about the sweep and across it (up to 25 deg), the sphere's top
// 75 to 100 mm away; back and forth alternately at 20 mm/s (slow: a time offset moves the points
// by the speed times it, the two directions the opposite ways).
std::vector<hw::ScanCommand> PlanSphereSweeps(const hw::CellConfig& cfg, const Targets& t,
                                              const Eigen::Matrix3d& R_home, int n) {
  std::vector<hw::ScanCommand> plan;
  const double r = t.sphere_radius_m;
  for (int k = 0; k < n; ++k) {
    const double yaw = hw::DegToRad(-40.0 + 80.0 * ((k * 5) % 9) / 8.0);
    const double roll = hw::DegToRad(25.0 * std::sin(1.3 * k + 0.4));
    const double pitch = hw::DegToRad(20.0 * std::cos(0.9 * k + 0.2));
    const double standoff = 0.075 + 0.025 * ((k * 3) % 5) / 4.0;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()) * R_home;
    hw::Pose X_BaseScanner = hw::Pose::Identity();
    X_BaseScanner.linear() = R;
    const double length = 2 * r + 0.02;
    const double direction = k % 2 == 0 ? 1.0 : -1.0;
    X_BaseScanner.translation() = t.sphere_centre - (r + standoff) * R.col(2) -
                                  direction * length / 2 * Eigen::Vector3d::UnitX();
    hw::ScanCommand c;
    c.X_BaseTcp_start =
        X_BaseScanner * cfg.calibration.X_FlangeScanner.inverse() * cfg.calibration.X_FlangeTcp;
    c.length_m = direction * length;
    c.speed_mps = 0.02;
    plan.push_back(c);
  }
  return plan;
}

// The sweeps over the block's edge: the line across the sweep, level, the block's top 90 mm away;
// each sweep from 25 mm before the edge's middle to 25 mm after it, at 100 mm/s, three each way.
std::vector<hw::ScanCommand> PlanEdgeSweeps(const hw::CellConfig& cfg, const Targets& t,
                                            const Eigen::Matrix3d& R_home) {
  std::vector<hw::ScanCommand> plan;
  for (int k = 0; k < 6; ++k) {
    const double direction = k % 2 == 0 ? 1.0 : -1.0;
    hw::Pose X_BaseScanner = hw::Pose::Identity();
    X_BaseScanner.linear() = R_home;
    X_BaseScanner.translation() = t.edge_point - 0.09 * R_home.col(2) -
                                  direction * 0.025 * Eigen::Vector3d::UnitX() +
                                  Eigen::Vector3d(0, 0.004 * (k / 2 - 1), 0);
    hw::ScanCommand c;
    c.X_BaseTcp_start =
        X_BaseScanner * cfg.calibration.X_FlangeScanner.inverse() * cfg.calibration.X_FlangeTcp;
    c.length_m = direction * 0.05;
    c.speed_mps = 0.1;
    plan.push_back(c);
  }
  return plan;
}

// The scanner's orientation for the boat's sweeps (the line across the base's x).
Eigen::Matrix3d SweepOrientation(const hw::CellConfig& cfg, const hw::ScannerInfo& info) {
  const std::vector<hw::ScanCommand> boat = DefaultBoatScan(cfg, info);
  if (boat.empty()) throw Error("calibrate: no boat scan to take the scanner's orientation from");
  return (boat.front().X_BaseTcp_start * cfg.calibration.X_FlangeTcp.inverse() *
          cfg.calibration.X_FlangeScanner)
      .linear();
}

}  // namespace

void RecordSweeps(std::ostream& err, Rig& rig, const hw::CellConfig& cfg, const Targets& t,
                  const CalibrationSettings& a, const std::filesystem::path& dir, Kind kind) {
  const Eigen::Matrix3d R_home = SweepOrientation(cfg, rig.Scanner()->Info());
  const std::vector<hw::ScanCommand> plan = kind == Kind::kScanner
                                                ? PlanSphereSweeps(cfg, t, R_home, a.views)
                                                : PlanEdgeSweeps(cfg, t, R_home);
  const BoatScan scan = ScanBoat(
      rig.Robot(), *rig.Scanner(), cfg, plan, std::chrono::milliseconds(120000),
      [&](int lane, int lanes, std::size_t profiles) {
        err << "sweep " << lane << "/" << lanes << ", " << profiles << " profiles\n" << std::flush;
      });
  perception::WriteProfiles(scan.profiles, dir / "profiles.bin");
  perception::WritePosesCsv(scan.poses, dir / "poses.csv");
  nlohmann::json windows = nlohmann::json::array();
  for (const auto& [b, e] : scan.windows)
    windows.push_back({{"sweep_begin_ns", b.count()}, {"sweep_end_ns", e.count()}});
  nlohmann::json record = {{"kind", NameOf(kind)},
                           {"config", cfg.source.string()},
                           {"poses", "TCP in the base (poses.csv), on the pose clock"},
                           {"sweeps", windows}};
  record.update(TargetJson(t, kind));
  WriteText(dir / "sweeps.json", record.dump(2) + "\n");
}

SweepsRecord ParseSweepsJson(std::string_view text, const std::string& name) {
  SweepsRecord s;
  try {
    s.record = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw Error(name + ": not JSON: " + e.what());
  }
  try {
    const nlohmann::json& sweeps = s.record.at("sweeps");
    if (!sweeps.is_array() || sweeps.empty())
      throw Error("sweeps: expected a list of at least one sweep");
    for (std::size_t i = 0; i < sweeps.size(); ++i) {
      const std::string at = "sweeps[" + std::to_string(i) + "]";
      const std::int64_t b = JsonInteger(sweeps[i], "sweep_begin_ns", 0, INT64_MAX, at);
      const std::int64_t e = JsonInteger(sweeps[i], "sweep_end_ns", 0, INT64_MAX, at);
      const std::string where = at + ": ";
      if (b < 0 || !(b < e))
        throw Error(where + "the sweep runs " + std::to_string(b) + " to " + std::to_string(e) +
                    " ns: it must begin, not before 0, before it ends");
      if (!s.windows.empty() && hw::Timestamp(b) < s.windows.back().second)
        throw Error(where + "the sweep begins before the one before ends");
      s.windows.emplace_back(hw::Timestamp(b), hw::Timestamp(e));
    }
    // The scanner's sweeps are over a sphere; the time offset's over an edge (no sphere).
    if (s.record.contains("sphere")) {
      const nlohmann::json& c = s.record.at("sphere").at("centre_planned_mm");
      if (!c.is_array() || c.size() != 3) throw Error("sphere: centre_planned_mm takes 3 numbers");
      for (std::size_t i = 0; i < 3; ++i)
        if (!c[i].is_number() || !(std::abs(c[i].get<double>()) <= 1e4))
          throw Error("sphere: centre_planned_mm is not 3 numbers within 10000 mm of the base");
      JsonReal(s.record.at("sphere"), "diameter_mm", 5, 500, "sphere");
    }
  } catch (const nlohmann::json::exception& e) {
    throw Error(name + ": " + e.what());
  } catch (const Error& e) {
    throw Error(name + ": " + e.what());
  }
  return s;
}

RecordedSweeps LoadSweeps(const std::filesystem::path& dir, const hw::CellConfig& cfg) {
  const std::filesystem::path file = dir / "sweeps.json";
  if (!std::filesystem::exists(file))
    throw Error("'" + file.string() + "' cannot be read: record sweeps first");
  SweepsRecord parsed = ParseSweepsJson(hw::ReadRegularFile(file, 64u << 20), file.string());
  RecordedSweeps s;
  s.record = std::move(parsed.record);
  const auto& windows = parsed.windows;
  const hw::PoseHistory tcp = perception::ReadPosesCsv(dir / "poses.csv");
  const hw::Pose X_TcpFlange = cfg.calibration.X_FlangeTcp.inverse();
  for (std::size_t i = 0; i < tcp.Size(); ++i)
    s.X_BaseFlange.Append(tcp.Sample(i).stamp, tcp.Sample(i).pose * X_TcpFlange);
  // The profiles taken inside a sweep (on the profile clock, with the configured offset).
  const hw::Timestamp offset =
      std::chrono::duration_cast<hw::Timestamp>(cfg.calibration.scanner_time_offset);
  for (hw::Profile& p : perception::ReadProfiles(dir / "profiles.bin")) {
    const hw::Timestamp at = p.stamp - offset;
    for (const auto& [b, e] : windows) {
      if (at >= b && at <= e) {
        s.profiles.push_back(std::move(p));
        break;
      }
    }
  }
  return s;
}

namespace {

// The sphere's points in each profile: those within 4 mm of the sphere's surface, placed in the
// base with the configured mount (or `X_FS`), the post below its equator left out.
std::vector<perception::SphereProfile> SpherePoints(const RecordedSweeps& s,
                                                    const hw::CellConfig& cfg, const hw::Pose& X_FS,
                                                    const Eigen::Vector3d& centre, double radius,
                                                    double band_m) {
  std::vector<perception::SphereProfile> out;
  const hw::Timestamp offset =
      std::chrono::duration_cast<hw::Timestamp>(cfg.calibration.scanner_time_offset);
  for (const hw::Profile& p : s.profiles) {
    const std::optional<hw::Pose> X_BF = s.X_BaseFlange.TryAt(p.stamp - offset);
    if (!X_BF) continue;
    const hw::Pose X_BS = *X_BF * X_FS;
    perception::SphereProfile sp;
    sp.X_BaseFlange = *X_BF;
    for (const hw::ProfilePoint& q : p.points) {
      if (!std::isfinite(q.z_m) || q.z_m <= 0) continue;
      const Eigen::Vector3d b = X_BS * Eigen::Vector3d(q.x_m, 0.0, q.z_m);
      if (std::abs((b - centre).norm() - radius) > band_m) continue;
      if (b.z() < centre.z() - 0.5 * radius) continue;
      sp.points_xz_m.emplace_back(q.x_m, q.z_m);
    }
    if (sp.points_xz_m.size() >= 5) out.push_back(std::move(sp));
  }
  return out;
}

// The sphere's centre from its points placed through the configured mount
// (perception::FitSphereCentre). Throws CalibrationError when too few points are near it.
Eigen::Vector3d SphereCentre(const RecordedSweeps& s, const hw::CellConfig& cfg,
                             Eigen::Vector3d centre, double radius) {
  const hw::Timestamp offset =
      std::chrono::duration_cast<hw::Timestamp>(cfg.calibration.scanner_time_offset);
  std::vector<Eigen::Vector3d> all;
  for (const hw::Profile& p : s.profiles) {
    const std::optional<hw::Pose> X_BF = s.X_BaseFlange.TryAt(p.stamp - offset);
    if (!X_BF) continue;
    const hw::Pose X_BS = *X_BF * cfg.calibration.X_FlangeScanner;
    for (std::size_t k = 0; k < p.points.size(); k += 4) {  // a quarter is plenty here
      const hw::ProfilePoint& q = p.points[k];
      if (!std::isfinite(q.z_m) || q.z_m <= 0) continue;
      const Eigen::Vector3d b = X_BS * Eigen::Vector3d(q.x_m, 0.0, q.z_m);
      if ((b - centre).norm() < radius + 0.02) all.push_back(b);
    }
  }
  return perception::FitSphereCentre(all, centre, radius);
}

}  // namespace

Outcome SolveScanner(const RecordedSweeps& s, const hw::CellConfig& cfg,
                     const std::optional<hw::CellConfig>& truth) {
  Eigen::Vector3d centre;
  double radius = 0.0;
  try {
    const auto& c = s.record.at("sphere").at("centre_planned_mm");
    centre =
        Eigen::Vector3d(c.at(0).get<double>(), c.at(1).get<double>(), c.at(2).get<double>()) * 1e-3;
    radius = s.record.at("sphere").at("diameter_mm").get<double>() * 0.5e-3;
  } catch (const nlohmann::json::exception& e) {
    throw Error("sweeps.json: sphere: " + std::string(e.what()));
  }
  // The planned centre is where the sphere is, roughly (on the cell, where the operator said):
  // the centre found first through the nominal mount, in narrowing bands; then the mount fitted
  // (a 6 mm band), then again with the result (a narrow one).
  centre = SphereCentre(s, cfg, centre, radius);
  std::vector<perception::SphereProfile> profiles =
      SpherePoints(s, cfg, cfg.calibration.X_FlangeScanner, centre, radius, 0.006);
  perception::ScannerExtrinsicsResult r =
      perception::CalibrateScannerOnSphere(profiles, radius, cfg.calibration.X_FlangeScanner);
  const int first_points = r.points;
  profiles = SpherePoints(s, cfg, r.X_FlangeScanner, r.sphere_centre_Base, radius,
                          std::max(0.0002, 5 * r.rms_m));
  r = perception::CalibrateScannerOnSphere(profiles, radius, r.X_FlangeScanner);
  Outcome o;
  o.edits = {{"calibration.X_FlangeScanner", PoseYamlOf(r.X_FlangeScanner)},
             {"calibration.residuals.scanner",
              RecordYaml({{"rms_mm", r.rms_m * 1e3},
                          {"points", r.points},
                          {"profiles", static_cast<double>(profiles.size())},
                          {"position_sd_mm", r.position_sd_m * 1e3},
                          {"angle_sd_deg", hw::RadToDeg(r.angle_sd_rad)}})}};
  const Eigen::Vector3d c = r.sphere_centre_Base * 1e3;
  o.lines.push_back("X_FlangeScanner: " + hw::FormatKuka(hw::ToKuka(r.X_FlangeScanner)));
  o.lines.push_back(
      Fmt("sphere fit: rms %.4f mm over %.0f points (%.0f in the first pass)", r.rms_m * 1e3,
          r.points, first_points) +
      Fmt(" from %g profiles; centre at %.2f", static_cast<double>(profiles.size()), c.x()) +
      Fmt(" %.2f %.2f mm", c.y(), c.z()));
  o.lines.push_back(Fmt("standard errors %.3f um, %.5f deg", r.position_sd_m * 1e6,
                        hw::RadToDeg(r.angle_sd_rad)));
  o.json = {{"X_FlangeScanner", PoseJson(r.X_FlangeScanner)},
            {"sphere_centre_mm", {c.x(), c.y(), c.z()}},
            {"rms_mm", r.rms_m * 1e3},
            {"points", r.points},
            {"iterations", r.iterations}};
  if (truth) {
    const hw::Pose& t = truth->calibration.X_FlangeScanner;
    const double dp = (r.X_FlangeScanner.translation() - t.translation()).norm() * 1e3;
    const double da = AngleDeg(r.X_FlangeScanner.linear(), t.linear());
    o.lines.push_back(Fmt("against the twin's truth: %.4f mm, %.4f deg", dp, da));
    o.json["error_against_truth"] = {{"position_mm", dp}, {"angle_deg", da}};
  }
  return o;
}

Outcome SolveTimeOffset(const RecordedSweeps& s, const hw::CellConfig& cfg,
                        const std::optional<hw::CellConfig>& truth) {
  const perception::TimeOffsetResult r =
      perception::EstimateTimeOffset(s.profiles, s.X_BaseFlange, cfg.calibration.X_FlangeScanner);
  // The configuration keeps whole microseconds.
  const double offset_ms = std::round(r.offset_s * 1e6) / 1e3;
  Outcome o;
  o.edits = {
      {"calibration.scanner_time_offset_ms", Fmt("%.3f", offset_ms)},
      {"calibration.residuals.time_offset", RecordYaml({{"rms_mm", r.rms_m * 1e3},
                                                        {"rms_at_zero_mm", r.rms_at_zero_m * 1e3},
                                                        {"edge_points", r.edge_points},
                                                        {"forward", r.forward},
                                                        {"backward", r.backward}})}};
  o.lines.push_back(Fmt("time offset: %.3f ms (profile clock minus pose clock)", offset_ms));
  o.lines.push_back(Fmt("edge points: %g (%g one way, %g back); off their line by %.4f mm rms",
                        r.edge_points, r.forward, r.backward, r.rms_m * 1e3) +
                    Fmt(" (%.4f mm with no offset)", r.rms_at_zero_m * 1e3));
  o.json = {{"offset_ms", offset_ms},
            {"rms_mm", r.rms_m * 1e3},
            {"rms_at_zero_mm", r.rms_at_zero_m * 1e3},
            {"edge_points", r.edge_points}};
  if (truth) {
    const double t =
        std::chrono::duration<double, std::milli>(truth->calibration.scanner_time_offset).count();
    o.lines.push_back(Fmt("against the twin's truth: %+.3f ms (true %.3f ms)", offset_ms - t, t));
    o.json["error_against_truth"] = {{"offset_ms", offset_ms - t}};
  }
  return o;
}

}  // namespace binpick::control::internal

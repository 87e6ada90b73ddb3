#include "calibration_session.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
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
#include <binpick/hw/numbers.hpp>
#include <binpick/hw/png.hpp>
#include <binpick/perception/calibration.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/image.hpp>

#include "calibration_common.hpp"
#include "cell_factory.hpp"
#include "clear_output.hpp"
#include "config_edit.hpp"

namespace binpick::control::internal {

using Kind = CalibrationKind;
using namespace calibration;

const char* NameOf(Kind k) {
  switch (k) {
    case Kind::kCamera:
      return "camera";
    case Kind::kHandEye:
      return "hand-eye";
    case Kind::kScanner:
      return "scanner";
    case Kind::kTimeOffset:
      return "time-offset";
  }
  return "";
}

namespace calibration {

std::string Fmt(const char* format, double a, double b, double c, double d) {
  char text[300];
  std::snprintf(text, sizeof text, format, a, b, c, d);
  return text;
}

nlohmann::json PoseJson(const hw::Pose& X) {
  const hw::KukaPose k = hw::ToKuka(X);
  return {{"xyz_mm", {k.x_mm, k.y_mm, k.z_mm}}, {"abc_deg", {k.a_deg, k.b_deg, k.c_deg}}};
}

hw::Pose PoseFromJson(const nlohmann::json& j, const std::string& where) {
  try {
    const auto xyz = j.at("xyz_mm").get<std::vector<double>>();
    const auto abc = j.at("abc_deg").get<std::vector<double>>();
    if (xyz.size() != 3 || abc.size() != 3) throw Error("xyz_mm and abc_deg take 3 numbers each");
    for (int i = 0; i < 3; ++i) {
      // Positions within 10 m of the base, angles within a turn either way.
      if (!(std::abs(xyz[static_cast<std::size_t>(i)]) <= 1e4))
        throw Error("xyz_mm[" + std::to_string(i) + "] = " +
                    FormatNumber(xyz[static_cast<std::size_t>(i)]) + ": not within 10000 mm");
      if (!(std::abs(abc[static_cast<std::size_t>(i)]) <= 360))
        throw Error("abc_deg[" + std::to_string(i) + "] = " +
                    FormatNumber(abc[static_cast<std::size_t>(i)]) + ": not within 360 deg");
    }
    return hw::FromKuka({xyz[0], xyz[1], xyz[2], abc[0], abc[1], abc[2]});
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": " + e.what());
  } catch (const Error& e) {
    throw Error(where + ": " + e.what());
  }
}

std::string PoseYamlOf(const hw::Pose& X) {
  const hw::KukaPose k = hw::ToKuka(X);
  return PoseYaml(k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg);
}

double AngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return hw::RadToDeg(Eigen::AngleAxisd(a.transpose() * b).angle());
}

}  // namespace calibration

// ---- The targets ------------------------------------------------------------------------------

// Where the targets stand by default: over the boat's centre (the board 60 mm above its floor,
// clear of the walls; the sphere's centre 75 mm above it), the block on the floor turned 30 deg so
// that its edge is slanted against the laser line. --target-mm moves the one in use.
Targets MakeTargets(const hw::CellConfig& cfg, const CalibrationSettings& a, Kind kind) {
  Targets t;
  t.board.inner_cols = a.board_cols;
  t.board.inner_rows = a.board_rows;
  t.board.square_m = a.square_mm * 1e-3;
  t.board.Check();
  if (!(a.sphere_diameter_mm > 0)) throw Error("--sphere-diameter-mm must be positive");
  t.sphere_radius_m = a.sphere_diameter_mm * 0.5e-3;
  const hw::Pose& boat = cfg.boat.X_BaseBoat;
  std::optional<Eigen::Vector3d> given;
  if (!a.target_mm.empty()) {
    if (a.target_mm.size() != 3) throw Error("--target-mm takes three numbers: x y z");
    given = Eigen::Vector3d(a.target_mm[0], a.target_mm[1], a.target_mm[2]) * 1e-3;
  }
  const bool board_kind = kind == Kind::kCamera || kind == Kind::kHandEye;
  t.board_centre =
      given && board_kind ? *given : Eigen::Vector3d(boat * Eigen::Vector3d(0, 0, 0.06));
  // Face up: the board's z points down, its y against the base's.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(hw::kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  t.X_BaseBoard.linear() = R;
  const double s = t.board.square_m;
  t.X_BaseBoard.translation() = t.board_centre - R * Eigen::Vector3d((a.board_cols - 1) * s / 2,
                                                                     (a.board_rows - 1) * s / 2, 0);
  t.sphere_centre = given && kind == Kind::kScanner
                        ? *given
                        : Eigen::Vector3d(boat * Eigen::Vector3d(0, 0, 0.075));
  t.X_BaseBlock.linear() =
      Eigen::AngleAxisd(hw::DegToRad(30.0), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  t.X_BaseBlock.translation() =
      given && kind == Kind::kTimeOffset
          ? *given
          : Eigen::Vector3d(boat * Eigen::Vector3d(0, 0, t.block_size_m.z() / 2));
  t.edge_point =
      t.X_BaseBlock * Eigen::Vector3d(-t.block_size_m.x() / 2, 0, t.block_size_m.z() / 2);
  return t;
}

namespace calibration {

nlohmann::json TargetJson(const Targets& t, Kind kind) {
  const Eigen::Vector3d c = t.sphere_centre * 1e3;
  const Eigen::Vector3d e = t.edge_point * 1e3;
  switch (kind) {
    case Kind::kCamera:
    case Kind::kHandEye:
      return {{"board",
               {{"inner_cols", t.board.inner_cols},
                {"inner_rows", t.board.inner_rows},
                {"square_mm", t.board.square_m * 1e3},
                {"X_BaseBoard_planned", PoseJson(t.X_BaseBoard)}}}};
    case Kind::kScanner:
      return {{"sphere",
               {{"diameter_mm", 2e3 * t.sphere_radius_m},
                {"centre_planned_mm", {c.x(), c.y(), c.z()}}}}};
    case Kind::kTimeOffset:
      return {{"edge", {{"middle_planned_mm", {e.x(), e.y(), e.z()}}}}};
  }
  return {};
}

}  // namespace calibration

// ---- The devices: the twin's or the cell's (cell_factory.hpp) ---------------------------------

// Brings up what the calibration needs (the robot and the camera or the scanner). Returns null,
// with the reason on err, when a device is not ready.
std::unique_ptr<Rig> MakeRig(const hw::CellConfig& cfg, const hw::CellConfig& truth,
                             const Targets& t, Kind kind, const CalibrationSettings& a,
                             std::ostream& err) {
  const bool needs_camera = kind == Kind::kCamera || kind == Kind::kHandEye;
  const Needs needs{needs_camera, !needs_camera};
  try {
    if (cfg.robot.backend != hw::RobotBackend::kTwin) {
      return MakeCellRig(cfg, needs,
                         std::chrono::milliseconds(static_cast<long>(a.robot_wait_s * 1000)), err);
    }
    // Where the twin's target really stands: where it was said to, or off it (a target put
    // somewhere else than the command was told, for tests of what is reported then).
    Eigen::Vector3d off = Eigen::Vector3d::Zero();
    if (!a.twin_target_offset_mm.empty()) {
      if (a.twin_target_offset_mm.size() != 3)
        throw Error("--twin-target-offset-mm takes three numbers: x y z");
      off = Eigen::Vector3d(a.twin_target_offset_mm[0], a.twin_target_offset_mm[1],
                            a.twin_target_offset_mm[2]) *
            1e-3;
    }
    hw::CalibrationTargets targets;
    if (needs_camera) {
      hw::Pose X = t.X_BaseBoard;
      X.translation() += off;
      targets.boards.push_back({X, t.board.inner_cols, t.board.inner_rows, t.board.square_m});
    } else if (kind == Kind::kScanner) {
      targets.spheres.push_back({t.sphere_centre + off, t.sphere_radius_m});
    } else {
      hw::Pose X = t.X_BaseBlock;
      X.translation() += off;
      targets.blocks.push_back({X, t.block_size_m});
    }
    TwinSensors sensors;
    sensors.seed = a.seed;
    sensors.scanner_latency_s =
        std::chrono::duration<double>(truth.calibration.scanner_time_offset).count();
    return MakeTargetsTwinRig(truth, targets, needs, sensors);
  } catch (const MixedDevices& e) {
    err << "binpick calibrate: " << e.what() << "\n";
  } catch (const DeviceNotReady& e) {
    err << "binpick calibrate: " << e.what() << "\n";
  }
  return nullptr;
}

}  // namespace binpick::control::internal

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <utility>

#include <yaml-cpp/yaml.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>

#include "config_reader.hpp"

#ifndef BINPICK_DEFAULT_CONFIG
#define BINPICK_DEFAULT_CONFIG "scenes/cell.yaml"
#endif

namespace binpick::hw {

namespace {

using namespace config;  // the reader: Problems, Section, Range ...

constexpr double kMm = 1e-3;
constexpr double kDeg = kPi / 180.0;

void ReadRobot(Section s, RobotConfig& robot) {
  s.Choice("backend", robot.backend,
           {{"twin", RobotBackend::kTwin}, {"kuka", RobotBackend::kKuka}});
  std::array<double, kNumJoints> home{};
  if (s.Numbers("home_deg", home, kDeg, Between(-360, 360))) {
    for (int i = 0; i < kNumJoints; ++i) robot.home[i] = home[static_cast<std::size_t>(i)];
  }
  s.PoseValue("camera_home", robot.X_BaseTcp_camera_home, true);
  s.Duration("pose_history_s", robot.pose_history, 1.0, Between(1, 600));
  Section speeds = s.Map("speeds");
  speeds.Double("ptp_percent", robot.speeds.ptp_fraction, 0.01, Positive(100));
  speeds.Double("acceleration_percent", robot.speeds.acceleration_fraction, 0.01, Positive(100));
  speeds.Double("lin_mm_s", robot.speeds.lin_speed_mps, kMm, Positive(2000));
  speeds.Double("scan_mm_s", robot.speeds.scan_speed_mps, kMm, Positive(500));
  speeds.Double("approach_mm", robot.speeds.approach_m, kMm, Positive(300));
  speeds.Finish();
  Section kuka = s.Map("kuka");
  kuka.Address("listen_address", robot.kuka.listen_address, false);
  kuka.Int("port", robot.kuka.port, Between(0, 65535));  // 0: any free port (tests)
  kuka.DeviceAddress("controller_address", robot.kuka.controller_address, false);
  kuka.Duration("cycle_ms", robot.kuka.cycle, 1e-3, Between(1, 100));
  kuka.Int("max_late_packets", robot.kuka.max_late_packets, Between(1, 1000));
  kuka.Duration("command_timeout_s", robot.kuka.command_timeout, 1.0, Positive(3600));
  kuka.Finish();
  Section built = s.Map("as_built");
  if (built.Present()) {
    RobotAsBuilt a;
    built.PoseValue("base", a.X_BaseRealBase);
    std::array<double, kNumJoints> offsets{};
    if (built.Numbers("joint_offsets_deg", offsets, kDeg, Between(-1, 1))) {
      for (int i = 0; i < kNumJoints; ++i) a.joint_offsets_rad[i] = offsets[i];
    }
    Section origins = built.Map("joint_origin_errors_mm");
    for (int i = 0; i < kNumJoints; ++i) {
      const std::string key = "A" + std::to_string(i + 1);
      origins.Vector3(key, a.joint_origin_errors_m[static_cast<std::size_t>(i)], kMm);
    }
    origins.Finish();
    built.Finish();
    robot.as_built = a;
  }
  s.Finish();
}

void ReadCamera(Section s, CameraConfig& camera) {
  s.Choice("backend", camera.backend,
           {{"twin", CameraBackend::kTwin}, {"basler", CameraBackend::kBasler}});
  s.Duration("exposure_us", camera.exposure, 1e-6, Between(10, 1e6));
  s.Double("gain_db", camera.gain_db, 1.0, Between(0, 48));
  s.Choice("trigger", camera.trigger,
           {{"software", TriggerMode::kSoftware}, {"line", TriggerMode::kLine}});
  Section in = s.Map("intrinsics");
  CameraIntrinsics& k = camera.intrinsics;
  // What the cameras binpick drives have (the Basler ace up to 5472 x 3648) and the twin renders.
  in.Int("width_px", k.width_px, Between(16, 8192));
  in.Int("height_px", k.height_px, Between(16, 8192));
  in.Double("fx_px", k.fx_px, 1.0, Positive(1e6));
  in.Double("fy_px", k.fy_px, 1.0, Positive(1e6));
  in.Double("cx_px", k.cx_px, 1.0, Range{});
  in.Double("cy_px", k.cy_px, 1.0, Range{});
  in.Numbers("distortion", k.distortion, 1.0, Between(-100, 100));
  in.Finish();
  Section basler = s.Map("basler");
  basler.DeviceAddress("address", camera.basler.address, true);
  basler.String("serial", camera.basler.serial);
  basler.Int("packet_size_bytes", camera.basler.packet_size_bytes, Between(576, 16000));
  basler.Int("inter_packet_delay_ticks", camera.basler.inter_packet_delay_ticks, Between(0, 1e9));
  basler.Duration("timeout_ms", camera.basler.timeout, 1e-3, Between(1, 60000));
  basler.String("line_trigger_source", camera.basler.line_trigger_source);
  basler.Int("buffers", camera.basler.buffers, Between(2, 64));
  basler.Int("frame_retries", camera.basler.frame_retries, Between(0, 10));
  basler.Finish();
  s.Finish();
}

void ReadScanner(Section s, ScannerConfig& scanner) {
  s.Choice("backend", scanner.backend,
           {{"twin", ScannerBackend::kTwin}, {"scancontrol", ScannerBackend::kScanControl}});
  s.String("model", scanner.model);
  s.Double("profile_rate_hz", scanner.profile_rate_hz, 1.0, Positive(10000));
  s.Int("points_per_profile", scanner.points_per_profile, Between(1, 4096));
  s.Duration("exposure_us", scanner.exposure, 1e-6, Between(1, 1e5));
  Section sc = s.Map("scancontrol");
  sc.DeviceAddress("address", scanner.scancontrol.address, true);
  sc.String("serial", scanner.scancontrol.serial);
  sc.Finish();
  s.Finish();
}

void ReadCalibration(Section s, Calibration& c) {
  s.PoseValue("X_FlangeTcp", c.X_FlangeTcp, true);
  s.PoseValue("X_FlangeCamera", c.X_FlangeCamera, true);
  s.PoseValue("X_FlangeScanner", c.X_FlangeScanner, true);
  s.Duration("scanner_time_offset_ms", c.scanner_time_offset, 1e-3, Between(-1000, 1000));
  // What binpick calibrate measured when it wrote the values above.
  Section residuals = s.Map("residuals");
  for (const char* k : {"camera", "hand_eye", "scanner", "time_offset"}) residuals.Record(k);
  residuals.Finish();
  s.Finish();
}

void ReadGeometry(Section& root, CellConfig& cfg) {
  Section boat = root.Map("boat");
  boat.PoseValue("X_BaseBoat", cfg.boat.X_BaseBoat, true);
  boat.Double("interior_length_mm", cfg.boat.interior_length_m, kMm, Positive(2000));
  boat.Double("interior_width_mm", cfg.boat.interior_width_m, kMm, Positive(2000));
  boat.Double("wall_height_mm", cfg.boat.wall_height_m, kMm, Positive(500));
  boat.Double("wall_thickness_mm", cfg.boat.wall_thickness_m, kMm, Positive(50));
  boat.Finish();
  Section pellet = root.Map("pellet");
  pellet.Double("diameter_mm", cfg.pellet.diameter_m, kMm, Positive(200));
  pellet.Double("length_mm", cfg.pellet.length_m, kMm, Positive(200));
  pellet.Double("density_g_cm3", cfg.pellet.density_kg_m3, 1000.0, Positive(25));
  pellet.Finish();
  Section tube = root.Map("tube");
  tube.PoseValue("X_BaseTube", cfg.tube.X_BaseTube, true);
  tube.Double("inner_diameter_mm", cfg.tube.inner_diameter_m, kMm, Positive(200));
  tube.Double("length_mm", cfg.tube.length_m, kMm, Positive(2000));
  tube.Double("mouth_uncertainty_mm", cfg.tube.mouth_uncertainty_m, kMm, NonNegative(100));
  tube.Finish();
  Section gripper = root.Map("gripper");
  gripper.Double("cup_diameter_mm", cfg.gripper.cup_diameter_m, kMm, Positive(100));
  gripper.Double("rod_diameter_mm", cfg.gripper.rod_diameter_m, kMm, Positive(100));
  gripper.Finish();
  Section safety = root.Map("safety", true);
  safety.Vector3("workspace_min_mm", cfg.safety.workspace_min, kMm, true);
  safety.Vector3("workspace_max_mm", cfg.safety.workspace_max, kMm, true);
  safety.Finish();
}

// Checks that relate several values. A check runs only when none of its inputs had a problem
// of its own (a mistake gets one message, not a cascade), and reports at the first of its keys
// that the file gives (a value that is only a default has no line).
void CrossCheck(const CellConfig& cfg, Problems& p) {
  using Keys = std::initializer_list<const char*>;
  auto good = [&](Keys keys) {
    return std::none_of(keys.begin(), keys.end(), [&](const char* k) { return p.IsBad(k); });
  };
  auto report = [&](Keys keys, const std::string& what) { p.AddAtFirstGiven(keys, what); };

  const auto& k = cfg.camera.intrinsics;
  const Keys width_keys = {"camera.intrinsics.cx_px", "camera.intrinsics.width_px"};
  if (good(width_keys) && !(k.cx_px >= 0 && k.cx_px <= k.width_px)) {
    report({"camera.intrinsics.cx_px", "camera.intrinsics.width_px", "camera.intrinsics"},
           "principal point cx = " + Number(k.cx_px) + " px must lie inside the image width [0, " +
               std::to_string(k.width_px) + "]");
  }
  const Keys height_keys = {"camera.intrinsics.cy_px", "camera.intrinsics.height_px"};
  if (good(height_keys) && !(k.cy_px >= 0 && k.cy_px <= k.height_px)) {
    report({"camera.intrinsics.cy_px", "camera.intrinsics.height_px", "camera.intrinsics"},
           "principal point cy = " + Number(k.cy_px) + " px must lie inside the image height [0, " +
               std::to_string(k.height_px) + "]");
  }
  if (good({"camera.backend", "camera.basler.address", "camera.basler.serial"}) &&
      cfg.camera.backend == CameraBackend::kBasler && cfg.camera.basler.address.empty() &&
      cfg.camera.basler.serial.empty()) {
    report({"camera.backend"},
           "basler needs camera.basler.address or camera.basler.serial to find the camera");
  }

  const ScannerModelInfo* model = FindScannerModel(cfg.scanner.model);
  bool rate_ok = good({"scanner.profile_rate_hz"});
  if (good({"scanner.model"}) && !model) {
    std::string names;
    for (const auto& m : KnownScannerModels()) names += (names.empty() ? "" : ", ") + m.name;
    report({"scanner.model"}, "unknown model '" + cfg.scanner.model + "' (known: " + names + ")");
  } else if (rate_ok && model && cfg.scanner.profile_rate_hz > model->max_profile_rate_hz) {
    report({"scanner.profile_rate_hz", "scanner.model"},
           Number(cfg.scanner.profile_rate_hz) + " Hz is above the " + model->name +
               "'s maximum of " + Number(model->max_profile_rate_hz) + " Hz");
    rate_ok = false;  // the exposure check below would only repeat this mistake
  }
  const int points = cfg.scanner.points_per_profile;
  if (good({"scanner.points_per_profile"}) && !IsScannerResolution(points)) {
    report({"scanner.points_per_profile"},
           "must be 160, 320, 640 or 1280, got " + std::to_string(points));
  }
  const double profile_period_s = 1.0 / cfg.scanner.profile_rate_hz;
  if (rate_ok && good({"scanner.exposure_us"}) &&
      std::chrono::duration<double>(cfg.scanner.exposure).count() >= profile_period_s) {
    report({"scanner.exposure_us", "scanner.profile_rate_hz", "scanner"},
           Number(static_cast<double>(cfg.scanner.exposure.count())) +
               " us does not fit in one profile period of " + Number(profile_period_s * 1e6) +
               " us at " + Number(cfg.scanner.profile_rate_hz) + " Hz");
  }

  const Keys tube_keys = {"tube.inner_diameter_mm", "pellet.diameter_mm"};
  if (good(tube_keys) && cfg.tube.inner_diameter_m <= cfg.pellet.diameter_m) {
    report({"tube.inner_diameter_mm", "pellet.diameter_mm", "tube"},
           "the tube's inner diameter of " + Number(cfg.tube.inner_diameter_m * 1e3) +
               " mm leaves no clearance for a pellet of diameter " +
               Number(cfg.pellet.diameter_m * 1e3) + " mm");
  }
  const Keys fit_keys = {"pellet.diameter_mm", "pellet.length_mm", "boat.interior_width_mm",
                         "boat.interior_length_mm"};
  if (good(fit_keys) && std::max(cfg.pellet.diameter_m, cfg.pellet.length_m) >=
                            std::min(cfg.boat.interior_length_m, cfg.boat.interior_width_m)) {
    report({"pellet.diameter_mm", "pellet.length_mm", "boat.interior_width_mm",
            "boat.interior_length_mm", "pellet", "boat"},
           "a pellet does not fit in the boat interior");
  }
  const Keys cup_keys = {"gripper.cup_diameter_mm", "pellet.diameter_mm"};
  if (good(cup_keys) && cfg.gripper.cup_diameter_m > cfg.pellet.diameter_m) {
    report({"gripper.cup_diameter_mm", "pellet.diameter_mm", "gripper"},
           "the cup's " + Number(cfg.gripper.cup_diameter_m * 1e3) +
               " mm is wider than the pellet (" + Number(cfg.pellet.diameter_m * 1e3) +
               " mm): it cannot seal on its end");
  }

  // The arm as built: the twin's truth, of the order of a real arm's errors (an error of
  // centimetres or degrees is a mistake in the file, not an arm).
  if (cfg.robot.as_built) {
    const RobotAsBuilt& a = *cfg.robot.as_built;
    if (good({"robot.backend"}) && cfg.robot.backend != RobotBackend::kTwin) {
      report({"robot.as_built", "robot.backend"},
             "is the twin's arm as built; a configuration for a real robot (backend kuka) "
             "cannot have one (a real arm is as it is built)");
    }
    const double base_mm = a.X_BaseRealBase.translation().norm() * 1e3;
    const double base_deg = RadToDeg(Eigen::AngleAxisd(a.X_BaseRealBase.linear()).angle());
    if (good({"robot.as_built.base"}) && (base_mm > 20.0 || base_deg > 1.0)) {
      report({"robot.as_built.base", "robot.as_built"},
             "the real base lies " + Number(base_mm) + " mm and " + Number(base_deg) +
                 " deg from the nominal one; at most 20 mm and 1 deg");
    }
    for (int i = 0; i < kNumJoints; ++i) {
      const std::string key = "robot.as_built.joint_origin_errors_mm.A" + std::to_string(i + 1);
      const double e_mm = a.joint_origin_errors_m[static_cast<std::size_t>(i)].norm() * 1e3;
      if (good({key.c_str()}) && e_mm > 5.0) {
        report({key.c_str(), "robot.as_built"},
               "an error of " + Number(e_mm) + " mm in a joint's origin; at most 5 mm");
      }
    }
  }

  // The safety envelope, then what must lie inside it.
  const SafetyEnvelope& env = cfg.safety;
  bool envelope_ok = p.Has("safety.workspace_min_mm") && p.Has("safety.workspace_max_mm");
  for (int i = 0; envelope_ok && i < 3; ++i) {
    if (env.workspace_min[i] >= env.workspace_max[i]) {
      report({"safety.workspace_min_mm"},
             std::string("xyz").substr(static_cast<std::size_t>(i), 1) + " = " +
                 Number(env.workspace_min[i] * 1e3) + " mm is not below workspace_max_mm (" +
                 Number(env.workspace_max[i] * 1e3) + " mm)");
      envelope_ok = false;
    }
  }
  if (envelope_ok) {
    auto must_be_inside = [&](const char* key, const Eigen::Vector3d& p_Base, const char* what) {
      if (!p.Has(key)) return;
      const std::string violation = env.Violation(p_Base);
      if (!violation.empty()) {
        report({key}, std::string(what) + " lies outside the safety envelope: " + violation);
      }
    };
    must_be_inside("robot.camera_home", cfg.robot.X_BaseTcp_camera_home.translation(),
                   "the camera home TCP position");
    must_be_inside("boat.X_BaseBoat", cfg.boat.X_BaseBoat.translation(), "the boat floor centre");
    must_be_inside("tube.X_BaseTube", cfg.tube.X_BaseTube.translation(), "the tube mouth");
  }

  // The arm must be able to stand where the configuration says.
  const Kr5Kinematics kinematics(cfg.calibration.X_FlangeTcp);
  const int joint = kinematics.Limits().FirstViolation(cfg.robot.home);
  if (good({"robot.home_deg"}) && joint >= 0) {
    report({"robot.home_deg", "robot"},
           "A" + std::to_string(joint + 1) + " = " + Number(RadToDeg(cfg.robot.home[joint])) +
               " deg is outside its limits [" + Number(RadToDeg(kinematics.Limits().min[joint])) +
               ", " + Number(RadToDeg(kinematics.Limits().max[joint])) + "]");
  }
  if (p.Has("robot.camera_home") && p.Has("calibration.X_FlangeTcp") && good({"robot.home_deg"})) {
    const IkResult ik = kinematics.Inverse(cfg.robot.X_BaseTcp_camera_home, cfg.robot.home);
    if (!ik.Reachable()) {
      report({"robot.camera_home"}, "unreachable with X_FlangeTcp: " + ik.reason);
    }
  }
  // Home must be a place the arm can stand: its flange and TCP inside the envelope (which keeps
  // them above the table), not only its axes within their limits.
  if (envelope_ok && good({"robot.home_deg", "calibration.X_FlangeTcp"}) && joint < 0) {
    const Pose flange = kinematics.ForwardFlange(cfg.robot.home);
    const Pose tcp = kinematics.Forward(cfg.robot.home);
    for (const auto& [what, X] :
         {std::pair<const char*, const Pose*>{"flange", &flange}, {"TCP", &tcp}}) {
      const std::string violation = env.Violation(X->translation());
      if (!violation.empty()) {
        char at[96];
        std::snprintf(at, sizeof at, "(%.1f, %.1f, %.1f mm)", X->translation().x() * 1e3,
                      X->translation().y() * 1e3, X->translation().z() * 1e3);
        report({"robot.home_deg", "robot"}, std::string("the ") + what + " at home " + at +
                                                " lies outside the safety envelope: " + violation);
        break;
      }
    }
  }
  // What is mounted on the flange sits within reach of it: a KR 5 arc carries 5 kg, a tool or
  // a sensor a few hundred millimetres long at most.
  for (const auto& [key, X] : {std::pair<const char*, const Pose*>{"calibration.X_FlangeTcp",
                                                                   &cfg.calibration.X_FlangeTcp},
                               {"calibration.X_FlangeCamera", &cfg.calibration.X_FlangeCamera},
                               {"calibration.X_FlangeScanner", &cfg.calibration.X_FlangeScanner}}) {
    if (!p.Has(key)) continue;
    const double d = X->translation().norm();
    if (!(d <= kMaxMountReach_m))
      report({key}, Number(std::round(d * 1e4) / 10) + " mm from the flange: a mount lies within " +
                        Number(kMaxMountReach_m * 1e3) + " mm of it");
  }
  // The sweep's profile spacing (scan speed over profile rate): dense enough that every pellet
  // is crossed by several profiles, not so dense that a lane's profiles outgrow the scan files.
  if (good({"robot.speeds.scan_mm_s", "scanner.profile_rate_hz", "pellet.diameter_mm"}) &&
      cfg.scanner.profile_rate_hz > 0) {
    const double spacing_m = cfg.robot.speeds.scan_speed_mps / cfg.scanner.profile_rate_hz;
    const double most_m = std::min(kMaxProfileSpacing_m, cfg.pellet.diameter_m / 4);
    if (!(spacing_m >= kMinProfileSpacing_m && spacing_m <= most_m))
      report({"robot.speeds.scan_mm_s", "scanner.profile_rate_hz", "robot"},
             "a scan at " + Number(cfg.robot.speeds.scan_speed_mps * 1e3) + " mm/s and " +
                 Number(cfg.scanner.profile_rate_hz) + " Hz spaces the profiles " +
                 Number(spacing_m * 1e3) + " mm apart (" +
                 Number(std::floor(cfg.boat.interior_length_m / spacing_m)) +
                 " across the boat); they must be " + Number(kMinProfileSpacing_m * 1e3) + " to " +
                 Number(most_m * 1e3) + " mm apart (at most a quarter of the pellet's diameter)");
  }
}

CellConfig Parse(const std::string& text, const std::string& name) {
  Problems problems(name);
  YAML::Node root;
  try {
    // yaml-cpp 0.7's LoadAll never returns on some damaged files (a line starting with a flow
    // indicator, then a broken key): the first document is loaded, a second one found by its
    // marker.
    root = YAML::Load(text);
    const int second = SecondDocumentLine(text);
    if (second > 0) {
      problems.Add(second, "",
                   "a second YAML document (after ---): a cell configuration is one document");
    }
  } catch (const YAML::ParserException& e) {
    problems.Add(e.mark.line + 1, "", "YAML syntax error: " + e.msg);
    throw ConfigError(problems.Sorted());
  }
  if (!root || root.IsNull()) {
    const int content = FirstContentLine(text);
    if (content > 0) {
      problems.Add(content, "",
                   "YAML syntax error: nothing could be read from here on (a line starting with "
                   "',', ']' or '}'?)");
    } else {
      problems.Add(1, "",
                   "the file is empty; a cell configuration needs at least robot, "
                   "calibration and safety");
    }
    throw ConfigError(problems.Sorted());
  }

  CellConfig cfg;
  Section top(problems, root, "", 1);
  if (!top.Present()) throw ConfigError(problems.Sorted());
  Section cell = top.Map("cell");
  cell.String("name", cfg.name);
  cell.Finish();
  ReadRobot(top.Map("robot", true), cfg.robot);
  ReadCamera(top.Map("camera"), cfg.camera);
  ReadScanner(top.Map("scanner"), cfg.scanner);
  ReadCalibration(top.Map("calibration", true), cfg.calibration);
  ReadGeometry(top, cfg);
  Section perception = top.Map("perception");
  perception.Bool("fusion", cfg.perception.fusion);
  perception.Finish();
  top.Finish();
  CrossCheck(cfg, problems);
  if (!problems.Empty()) throw ConfigError(problems.Sorted());
  return cfg;
}

}  // namespace

bool SafetyEnvelope::Contains(const Eigen::Vector3d& p) const { return Violation(p).empty(); }

Result<Joints> PlanTarget(const SafetyEnvelope& envelope, const Kr5Kinematics& kinematics,
                          const Pose& X_BaseTcp, const Joints& near) {
  const std::string violation = envelope.Violation(X_BaseTcp.translation());
  if (!violation.empty()) {
    return Result<Joints>::Fail("target " + FormatKuka(ToKuka(X_BaseTcp)) +
                                " is outside the safety envelope: " + violation);
  }
  const IkResult ik = kinematics.Inverse(X_BaseTcp, near);
  if (!ik.Reachable() || !ik.nearest) {
    return Result<Joints>::Fail("target " + FormatKuka(ToKuka(X_BaseTcp)) +
                                " is unreachable: " + ik.reason);
  }
  return ik.solutions[*ik.nearest].q;
}

std::string SafetyEnvelope::Violation(const Eigen::Vector3d& p) const {
  std::string text;
  const char* axes = "XYZ";
  for (int i = 0; i < 3; ++i) {
    char part[160] = "";
    if (std::isnan(p[i])) {
      std::snprintf(part, sizeof part, "%c is not a number", axes[i]);
    } else if (p[i] < workspace_min[i]) {
      std::snprintf(part, sizeof part, "%c = %.1f mm is %.1f mm below the minimum %.1f mm", axes[i],
                    p[i] * 1e3, (workspace_min[i] - p[i]) * 1e3, workspace_min[i] * 1e3);
    } else if (p[i] > workspace_max[i]) {
      std::snprintf(part, sizeof part, "%c = %.1f mm is %.1f mm above the maximum %.1f mm", axes[i],
                    p[i] * 1e3, (p[i] - workspace_max[i]) * 1e3, workspace_max[i] * 1e3);
    }
    if (part[0] != '\0') text += (text.empty() ? "" : "; ") + std::string(part);
  }
  return text;
}

CellConfig ParseCellConfig(const std::string& yaml_text, const std::string& name) {
  return Parse(yaml_text, name);
}

CellConfig LoadCellConfig(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    throw ConfigError("cannot open cell configuration '" + file.string() +
                      "': " + std::strerror(errno));
  }
  if (std::filesystem::is_directory(file)) {
    throw ConfigError("cell configuration '" + file.string() + "' is a directory, not a file");
  }
  std::ostringstream text;
  text << in.rdbuf();
  CellConfig cfg = Parse(text.str(), file.string());
  cfg.source = file;
  return cfg;
}

std::filesystem::path DefaultConfigPath() {
  if (const char* env = std::getenv("BINPICK_CONFIG"); env && *env) return env;
  return BINPICK_DEFAULT_CONFIG;
}

std::string_view ToString(RobotBackend b) { return b == RobotBackend::kTwin ? "twin" : "kuka"; }
std::string_view ToString(CameraBackend b) { return b == CameraBackend::kTwin ? "twin" : "basler"; }
std::string_view ToString(ScannerBackend b) {
  return b == ScannerBackend::kTwin ? "twin" : "scancontrol";
}

}  // namespace binpick::hw

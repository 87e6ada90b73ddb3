// A calibration session (ARCHITECTURE.md's calibration): the targets, where the robot takes the
// views or sweeps of them, the recording of those into a folder (views.json and PNGs, or
// sweeps.json, profiles.bin and poses.csv), loading a folder again, and solving it into the
// configuration's new values with their residuals. The perception library does the fits;
// `binpick calibrate` (cli/cli_calibrate.cpp) parses its arguments and calls this.
//
// The targets: a checkerboard lying face up (camera and hand-eye), a matte sphere on a post
// (scanner on the flange), a block with a sharp straight edge (time offset). On the twin they
// stand at the defaults, in a world built from the cell as built (--twin-truth), which the
// calibration has to find; the outcome then carries its errors against that truth. On the cell
// the operator places the target and says where, roughly (target_mm).
//
// Failures: exceptions (binpick::Error; perception::CalibrationError when a fit is refused).
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/pose.hpp>
#include <binpick/hw/pose_history.hpp>
#include <binpick/hw/profile_scanner.hpp>
#include <binpick/perception/calibration.hpp>

#include "cell_factory.hpp"

namespace binpick::control::internal {

enum class CalibrationKind { kCamera, kHandEye, kScanner, kTimeOffset };
/// camera, hand-eye, scanner, time-offset.
const char* NameOf(CalibrationKind k);

/// What a session is asked (binpick calibrate's options).
struct CalibrationSettings {
  std::string config;
  std::string twin_truth;  // the twin as built; empty: the config itself
  std::string from;        // a recorded folder: solve it again, no robot
  std::string out;         // where the recording and the results go
  std::string write;       // the new configuration; default <out>/cell.calibrated.yaml
  int views = 20;          // camera views, or sweeps of the sphere
  std::uint64_t seed = 1;  // the twin sensors' noise
  int board_cols = 11;     // inner corners
  int board_rows = 8;
  double square_mm = 15.0;
  double sphere_diameter_mm = 30.0;
  std::vector<double> target_mm;  // where the target is, roughly (base frame)
  double robot_wait_s = 60.0;
  std::vector<double> twin_target_offset_mm;  // the twin's target stands this far off --target-mm
};

/// Where the targets stand (base frame), from the configuration and the settings.
struct Targets {
  perception::Checkerboard board;
  hw::Pose X_BaseBoard = hw::Pose::Identity();  // the board frame (first inner corner)
  Eigen::Vector3d board_centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d sphere_centre = Eigen::Vector3d::Zero();
  double sphere_radius_m = 0.015;
  hw::Pose X_BaseBlock = hw::Pose::Identity();
  Eigen::Vector3d block_size_m = Eigen::Vector3d(0.08, 0.10, 0.01);
  Eigen::Vector3d edge_point = Eigen::Vector3d::Zero();  // the middle of the edge swept across
};

Targets MakeTargets(const hw::CellConfig& cfg, const CalibrationSettings& a, CalibrationKind kind);

/// The robot and the camera (camera, hand-eye) or the scanner (scanner, time offset), up: the
/// twin's on a world of the targets made from `truth`, or the cell's (cell_factory.hpp). Null,
/// with the reason on err, when a device is not ready.
std::unique_ptr<Rig> MakeRig(const hw::CellConfig& cfg, const hw::CellConfig& truth,
                             const Targets& t, CalibrationKind kind, const CalibrationSettings& a,
                             std::ostream& err);

/// Takes the views (views.json and view_NN.png in dir) or the sweeps (sweeps.json, profiles.bin,
/// poses.csv); progress on err. Throws Error when the robot does not reach a view.
void RecordCameraViews(std::ostream& err, Rig& rig, const hw::CellConfig& cfg, const Targets& t,
                       const CalibrationSettings& a, const std::filesystem::path& dir,
                       CalibrationKind kind);
void RecordSweeps(std::ostream& err, Rig& rig, const hw::CellConfig& cfg, const Targets& t,
                  const CalibrationSettings& a, const std::filesystem::path& dir,
                  CalibrationKind kind);

/// A recorded folder, loaded again.
struct RecordedViews {
  perception::Checkerboard board;
  std::vector<hw::Pose> X_BaseFlange;
  std::vector<perception::CornerView> corners;
  std::vector<std::string> images;
  int width = 0, height = 0;
};

struct RecordedSweeps {
  std::vector<hw::Profile> profiles;  // those inside a sweep
  hw::PoseHistory X_BaseFlange{0, std::chrono::milliseconds(100)};
  nlohmann::json record;
};

/// What views.json says: the board, and each view's image (a plain file name in the folder) and
/// flange pose. Throws binpick::Error naming `name`, the view and the key.
struct ViewsRecord {
  perception::Checkerboard board;
  std::vector<std::string> images;
  std::vector<hw::Pose> X_BaseFlange;
};
ViewsRecord ParseViewsJson(std::string_view text, const std::string& name);
/// What sweeps.json says: the sweep windows (pose clock; each before it ends, after the one
/// before) and, for the scanner's sweeps, the sphere (its planned centre within 10 m, its
/// diameter 5 to 500 mm; the time offset's sweeps cross an edge and have none).
struct SweepsRecord {
  nlohmann::json record;
  std::vector<std::pair<hw::Timestamp, hw::Timestamp>> windows;
};
SweepsRecord ParseSweepsJson(std::string_view text, const std::string& name);

/// The folder's records and files (regular files only; hw/files.hpp), as recorded.
RecordedViews LoadViews(const std::filesystem::path& dir, std::ostream& err);
RecordedSweeps LoadSweeps(const std::filesystem::path& dir, const hw::CellConfig& cfg);

/// What a solve gives: the configuration's new values, the report, the lines to print.
struct Outcome {
  std::vector<std::pair<std::string, std::string>> edits;  // key path, YAML value
  nlohmann::json json;
  std::vector<std::string> lines;  // what is printed
};

/// The fits (`truth`: the twin as built, to report the errors against it). Throw
/// perception::CalibrationError when a fit is refused.
Outcome SolveCamera(const RecordedViews& v, const std::filesystem::path& dir,
                    const std::optional<hw::CellConfig>& truth);
Outcome SolveHandEye(const RecordedViews& v, const hw::CellConfig& cfg,
                     const std::filesystem::path& dir, const std::optional<hw::CellConfig>& truth);
Outcome SolveScanner(const RecordedSweeps& s, const hw::CellConfig& cfg,
                     const std::optional<hw::CellConfig>& truth);
Outcome SolveTimeOffset(const RecordedSweeps& s, const hw::CellConfig& cfg,
                        const std::optional<hw::CellConfig>& truth);

}  // namespace binpick::control::internal

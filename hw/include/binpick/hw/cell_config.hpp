// The cell configuration: one YAML file (scenes/cell.yaml by default) that says which backend
// each device uses, how to reach it, the calibration, and the geometry of the cell.
//
// In the file, lengths are in mm and angles in degrees, with the unit in the key
// (`diameter_mm`); poses are {xyz_mm: [x, y, z], abc_deg: [a, b, c]} in KUKA's convention.
// In these structs everything is SI (m, rad, s) or std::chrono. Each field's default is the
// twin cell of REFERENCE.md.
#pragma once

#include <array>
#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/kr5.hpp>
#include <binpick/hw/pose.hpp>
#include <binpick/hw/result.hpp>

namespace binpick::hw {

enum class RobotBackend { kTwin, kKuka };
enum class CameraBackend { kTwin, kBasler };
enum class ScannerBackend { kTwin, kScanControl };
enum class TriggerMode { kSoftware, kLine };

/// The PC side of the RSI Ethernet link (PROTOCOL.md).
struct KukaLinkConfig {
  std::string listen_address = "0.0.0.0";  // IPv4 address the PC's server binds
  int port = 49152;  // TCP port the controller connects to; 0 = any free one (tests)
  std::string controller_address = "127.0.0.1";      // the only peer accepted
  std::chrono::milliseconds cycle{12};               // RSI interpolation cycle
  int max_late_packets = 10;                         // eERXmaxLatePackages on the controller
  std::chrono::milliseconds command_timeout{60000};  // longest a command may take
};

struct RobotSpeeds {
  double ptp_fraction = 0.5;           // of each axis's maximum speed ($VEL_AXIS, 0..1]
  double acceleration_fraction = 0.5;  // $ACC_AXIS (0..1]
  double lin_speed_mps = 0.25;         // m/s, $VEL.CP for LIN moves
  double scan_speed_mps = 0.1;         // m/s, during the laser sweep
  double approach_m = 0.05;            // m, pick approach distance above the grasp
};

/// The arm as built: what a real KR 5 differs from its drawings by, which its controller's
/// kinematics (and so every pose it reports) do not know. Only the twin reads it, from the
/// configuration it is built from (`--twin-truth`, scenes/cell-as-built.yaml); a controller's
/// configuration has none (`binpick config check` refuses one with `backend: kuka`).
struct RobotAsBuilt {
  Pose X_BaseRealBase = Pose::Identity();  // the arm's real base in the base frame the cell uses
  std::array<double, kNumJoints> joint_offsets_rad{};  // the physical angle minus the reported one
  // Added to each joint's origin (the MJCF body of link_i), in its parent's frame, m: the link
  // lengths and offsets as machined.
  std::array<Eigen::Vector3d, kNumJoints> joint_origin_errors_m{
      Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
      Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
};

struct RobotConfig {
  RobotBackend backend = RobotBackend::kTwin;
  Joints home = JointsFromDegrees({0, -90, 90, 0, 90, 0});  // rad
  Pose X_BaseTcp_camera_home = Pose::Identity();            // where the camera images the boat from
  RobotSpeeds speeds;
  KukaLinkConfig kuka;
  std::chrono::milliseconds pose_history{30000};  // how long published poses are kept
  std::optional<RobotAsBuilt> as_built;           // the twin's arm as built; none: as drawn
};

/// Pinhole intrinsics with OpenCV's distortion model (k1 k2 p1 p2 k3).
struct CameraIntrinsics {
  int width_px = 1280;
  int height_px = 1024;
  double fx_px = 1800.0;
  double fy_px = 1800.0;
  double cx_px = 640.0;
  double cy_px = 512.0;
  std::array<double, 5> distortion{0, 0, 0, 0, 0};
};

struct BaslerConfig {
  std::string address;                        // IPv4 address of the camera; empty: open by serial
  std::string serial;                         // empty: any (only when address is set)
  int packet_size_bytes = 1500;               // GevSCPSPacketSize (jumbo frames: up to 9000)
  int inter_packet_delay_ticks = 0;           // GevSCPD
  std::chrono::milliseconds timeout{2000};    // longest wait for a frame
  std::string line_trigger_source = "Line1";  // the input a line trigger comes on
  int buffers = 4;                            // stream buffers in the pool
  int frame_retries = 2;  // frames with missing packets retried before Grab fails
};

struct CameraConfig {
  CameraBackend backend = CameraBackend::kTwin;
  std::chrono::microseconds exposure{10000};
  double gain_db = 0.0;
  TriggerMode trigger = TriggerMode::kSoftware;
  CameraIntrinsics intrinsics;
  BaslerConfig basler;
};

/// What binpick knows of a scanCONTROL model (REFERENCE.md).
struct ScannerModelInfo {
  std::string name;                // "scanCONTROL2900-50"
  double scale_m = 0.0;            // k: metres per raw unit
  double z_offset_m = 0.0;         // z0
  double max_profile_rate_hz = 0;  // Hz
  // The nominal measuring range along z and the laser line's length at its ends, m
  // (REFERENCE.md; uncertain values are marked in KnownScannerModels()).
  double range_near_m = 0.0;
  double range_far_m = 0.0;
  double line_near_m = 0.0;
  double line_far_m = 0.0;
};

/// The models binpick can decode; the names accepted in `scanner.model`.
const std::vector<ScannerModelInfo>& KnownScannerModels();
/// The known model of that name, or null.
const ScannerModelInfo* FindScannerModel(const std::string& name);
/// Whether a scanCONTROL has that many points per profile (160, 320, 640 or 1280).
bool IsScannerResolution(int points);

struct ScanControlConfig {
  std::string address;  // IPv4 address of the sensor; empty: the first one found
  std::string serial;
};

struct ScannerConfig {
  ScannerBackend backend = ScannerBackend::kTwin;
  std::string model = "scanCONTROL2900-50";
  double profile_rate_hz = 200.0;  // Hz
  int points_per_profile = 1280;   // 160, 320, 640 or 1280
  std::chrono::microseconds exposure{1000};
  ScanControlConfig scancontrol;
};

/// Calibrated transforms, by frame name (ARCHITECTURE.md).
struct Calibration {
  Pose X_FlangeTcp = Pose::Identity();      // suction cup tip, z along the rod out of the cup
  Pose X_FlangeCamera = Pose::Identity();   // camera optical frame (z along the view)
  Pose X_FlangeScanner = Pose::Identity();  // scanner frame (x along the line, z measuring)
  std::chrono::microseconds scanner_time_offset{0};  // profile clock minus pose clock
};

/// The boat frame sits at the centre of the interior floor, x along its length, z up.
struct BoatConfig {
  Pose X_BaseBoat = Pose::Identity();
  double interior_length_m = 0.270;
  double interior_width_m = 0.150;
  double wall_height_m = 0.050;
  double wall_thickness_m = 0.003;
};

struct PelletConfig {
  double diameter_m = 0.012;
  double length_m = 0.014;
  double density_kg_m3 = 6000.0;
};

/// The tube frame sits at the centre of the mouth, z up along the tube axis.
struct TubeConfig {
  Pose X_BaseTube = Pose::Identity();  // nominal; the real mouth is within mouth_uncertainty
  double inner_diameter_m = 0.013;
  double length_m = 0.150;
  double mouth_uncertainty_m = 0.010;
};

struct GripperConfig {
  double cup_diameter_m = 0.008;
  double rod_diameter_m = 0.010;
};

/// How the PC finds the pellets.
struct PerceptionConfig {
  /// Refine the scan's detections with the camera image (perception/fusion.hpp). Off unless the
  /// site's own ablation (eval-perception) shows it helps: on the twin it does not (README.md).
  bool fusion = false;
};

/// The box the TCP must stay inside, in the robot base frame.
struct SafetyEnvelope {
  Eigen::Vector3d workspace_min = Eigen::Vector3d::Zero();  // m
  Eigen::Vector3d workspace_max = Eigen::Vector3d::Zero();  // m
  bool Contains(const Eigen::Vector3d& p_BaseTcp) const;
  /// Empty when inside; else which coordinate is out and by how much, in mm.
  std::string Violation(const Eigen::Vector3d& p_BaseTcp) const;
};

/// The axes a robot would reach `X_BaseTcp` with, starting from `near` (the inverse solution a
/// PTP from there takes), or the error naming the target and the reason: outside the envelope,
/// or unreachable within the joint limits. What every robot checks before it moves.
Result<Joints> PlanTarget(const SafetyEnvelope& envelope, const Kr5Kinematics& kinematics,
                          const Pose& X_BaseTcp, const Joints& near);

struct CellConfig {
  std::filesystem::path source;  // the file it was loaded from
  std::string name;
  RobotConfig robot;
  CameraConfig camera;
  ScannerConfig scanner;
  Calibration calibration;
  BoatConfig boat;
  PelletConfig pellet;
  TubeConfig tube;
  GripperConfig gripper;
  SafetyEnvelope safety;
  PerceptionConfig perception;
};

/// Plausibility limits the loader checks (with file:line: key: what): a mount lies within
/// kMaxMountReach_m of the flange; the sweep's profiles are kMinProfileSpacing_m to
/// min(kMaxProfileSpacing_m, a quarter of the pellet's diameter) apart; robot.home_deg puts the
/// flange and the TCP inside the safety envelope; device addresses are unicast (no 0.0.0.0, no
/// broadcast or multicast); images are 16 to 8192 px each way.
inline constexpr double kMaxMountReach_m = 0.5;
inline constexpr double kMinProfileSpacing_m = 0.01e-3;
inline constexpr double kMaxProfileSpacing_m = 2e-3;

/// Loads and validates a cell configuration. Every problem in the file (syntax, unknown or
/// duplicate keys, wrong types, values out of range, inconsistent values) is collected and
/// thrown together as one ConfigError whose Problems() are "file:line: key: what is wrong".
CellConfig LoadCellConfig(const std::filesystem::path& file);

/// As LoadCellConfig, from YAML text; `name` stands for the file in messages.
CellConfig ParseCellConfig(const std::string& yaml_text, const std::string& name);

/// The default configuration file: $BINPICK_CONFIG if set, else scenes/cell.yaml of the source
/// tree binpick was built from.
std::filesystem::path DefaultConfigPath();

std::string_view ToString(RobotBackend b);
std::string_view ToString(CameraBackend b);
std::string_view ToString(ScannerBackend b);

}  // namespace binpick::hw

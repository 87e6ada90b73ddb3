#include <cctype>
#include <fstream>
#include <random>
#include <typeinfo>

#include <gtest/gtest.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>

namespace binpick::hw {
namespace {

const std::string kDefaultConfig = std::string(BINPICK_SCENES_DIR) + "/cell.yaml";

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A minimal valid configuration; tests edit it.
const char* kMinimal = R"(robot:
  camera_home: {xyz_mm: [750, 0, 600], abc_deg: [180, 0, 180]}
calibration:
  X_FlangeTcp: {xyz_mm: [0, 0, 180], abc_deg: [90, 0, 0]}
  X_FlangeCamera: {xyz_mm: [70, 0, 40], abc_deg: [90, 0, 0]}
  X_FlangeScanner: {xyz_mm: [-70, 0, 60], abc_deg: [0, 0, 0]}
boat:
  X_BaseBoat: {xyz_mm: [750, 0, 100], abc_deg: [0, 0, 0]}
tube:
  X_BaseTube: {xyz_mm: [500, 400, 150], abc_deg: [0, 0, 0]}
safety:
  workspace_min_mm: [250, -700, 60]
  workspace_max_mm: [1300, 700, 1400]
)";

std::vector<std::string> ProblemsOf(const std::string& text) {
  try {
    ParseCellConfig(text, "test.yaml");
  } catch (const ConfigError& e) {
    return e.Problems();
  }
  return {};
}

TEST(CellConfig, TheDefaultFileLoadsWithItsValues) {
  const CellConfig cfg = LoadCellConfig(kDefaultConfig);
  EXPECT_EQ(cfg.name, "binpick-twin");
  EXPECT_EQ(cfg.robot.backend, RobotBackend::kTwin);
  EXPECT_EQ(cfg.camera.backend, CameraBackend::kTwin);
  EXPECT_EQ(cfg.scanner.backend, ScannerBackend::kTwin);
  EXPECT_EQ(cfg.robot.kuka.cycle, std::chrono::milliseconds(12));
  EXPECT_EQ(cfg.robot.kuka.port, 49152);
  EXPECT_NEAR(cfg.robot.speeds.scan_speed_mps, 0.1, 1e-12);
  EXPECT_NEAR(cfg.robot.speeds.ptp_fraction, 0.5, 1e-12);
  EXPECT_EQ(cfg.camera.intrinsics.width_px, 1280);
  EXPECT_EQ(cfg.camera.exposure, std::chrono::microseconds(10000));
  EXPECT_NEAR(cfg.pellet.diameter_m, 0.012, 1e-12);
  EXPECT_NEAR(cfg.pellet.density_kg_m3, 6000, 1e-9);
  EXPECT_NEAR(cfg.tube.inner_diameter_m, 0.013, 1e-12);
  EXPECT_NEAR(cfg.boat.interior_length_m, 0.270, 1e-12);
  EXPECT_TRUE(cfg.calibration.X_FlangeTcp.translation().isApprox(Eigen::Vector3d(0, 0, 0.18)));
  EXPECT_TRUE(cfg.safety.workspace_max.isApprox(Eigen::Vector3d(1.3, 0.7, 1.4)));
  EXPECT_EQ(cfg.source, kDefaultConfig);
}

TEST(CellConfig, MinimalFileTakesDefaults) {
  const CellConfig cfg = ParseCellConfig(kMinimal, "test.yaml");
  EXPECT_EQ(cfg.scanner.model, "scanCONTROL2900-50");
  EXPECT_EQ(cfg.scanner.points_per_profile, 1280);
  EXPECT_TRUE(cfg.robot.X_BaseTcp_camera_home.linear().col(2).isApprox(-Eigen::Vector3d::UnitZ()));
}

TEST(CellConfig, MissingFile) {
  try {
    LoadCellConfig("/nonexistent/cell.yaml");
    FAIL() << "no exception";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()),
              "cannot open cell configuration '/nonexistent/cell.yaml': No such file or directory");
  }
}

TEST(CellConfig, UnknownKeyWithSuggestion) {
  std::string text = kMinimal;
  text += "pellet:\n  diameter_nm: 12\n";
  const auto problems = ProblemsOf(text);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0],
            "test.yaml:15: pellet.diameter_nm: unknown key (did you mean 'diameter_mm'?)");
}

TEST(CellConfig, WrongType) {
  std::string text = kMinimal;
  text += "pellet:\n  diameter_mm: twelve\n";
  const auto problems = ProblemsOf(text);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0], "test.yaml:15: pellet.diameter_mm: expected a number, got 'twelve'");
}

TEST(CellConfig, QuotedNumberIsText) {
  std::string text = kMinimal;
  text += "scanner:\n  points_per_profile: \"640\"\n";
  const auto problems = ProblemsOf(text);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0],
            "test.yaml:15: scanner.points_per_profile: expected a whole number, got '640'");
}

TEST(CellConfig, SyntaxErrorHasALine) {
  const auto problems = ProblemsOf("robot:\n  backend: [twin\n");
  ASSERT_EQ(problems.size(), 1u);
  // yaml-cpp notices the unclosed list at the end of the text, on line 3.
  EXPECT_EQ(problems[0], "test.yaml:3: YAML syntax error: end of sequence flow not found");
}

TEST(CellConfig, EmptyFile) {
  const auto problems = ProblemsOf("");
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].find("empty"), std::string::npos);
}

TEST(CellConfig, ManyMistakesOneMessageEachWithItsLine) {
  const std::string text = R"(cell:
  name: broken
robot:
  backend: fanuc
  home_deg: [0, -90, 170, 0, 90, 0]
  camera_home: {xyz_mm: [750, 0, 600], abc_deg: [0, 0]}
  speeds:
    lin_mm_s: -5
  kuka:
    port: 70000
    controller_address: 192.168.1
camera:
  intrinsics:
    fx_px: 0
    cx_px: 2000
scanner:
  model: scanCONTROL9999
  exposure_us: 50000
calibration:
  X_FlangeTcp: {xyz_mm: [0, 0, 180], abc_deg: [90, 0, 0]}
  X_FlangeCamera: {xyz_mm: [70, 0, 40], abc_deg: [90, 0, 0]}
  X_FlangeScanner: {xyz_mm: [-70, 0, 60], abc_deg: [0, 0, 0]}
  X_FlangeScanner: {xyz_mm: [-70, 0, 60], abc_deg: [0, 0, 0]}
boat:
  X_BaseBoat: {xyz_mm: [750, 0, 100], abc_deg: [0, 0, 0]}
tube:
  X_BaseTube: {xyz_mm: [500, 400, 150], abc_deg: [0, 0, 0]}
  inner_diameter_mm: 11
safety:
  workspace_min_mm: [250, -700, 60]
  workspace_max_mm: [1300, 700, 500]
colour: blue
)";
  const std::vector<std::string> expected = {
      // In file order, one message per mistake.
      "test.yaml:4: robot.backend: must be one of twin, kuka, got 'fanuc'",
      "test.yaml:5: robot.home_deg: A3 = 170 deg is outside its limits [-15, 158]",
      "test.yaml:6: robot.camera_home.abc_deg: expected a list of 3 numbers, got a list of 2",
      "test.yaml:8: robot.speeds.lin_mm_s: must be in (0, 2000], got -5",
      "test.yaml:10: robot.kuka.port: must be in [0, 65535], got 70000",
      "test.yaml:11: robot.kuka.controller_address: expected an IPv4 address like 192.168.1.10, "
      "got '192.168.1'",
      "test.yaml:14: camera.intrinsics.fx_px: must be in (0, 1000000], got 0",
      "test.yaml:15: camera.intrinsics.cx_px: principal point cx = 2000 px must lie inside the "
      "image width [0, 1280]",
      "test.yaml:17: scanner.model: unknown model 'scanCONTROL9999' (known: scanCONTROL2900-50, "
      "scanCONTROL2900-100)",
      "test.yaml:18: scanner.exposure_us: 50000 us does not fit in one profile period of 5000 us "
      "at 200 Hz",
      "test.yaml:23: calibration.X_FlangeScanner: given twice (first at line 22)",
      "test.yaml:28: tube.inner_diameter_mm: the tube's inner diameter of 11 mm leaves no "
      "clearance for a pellet of diameter 12 mm",
      "test.yaml:32: colour: unknown key (known here: boat, calibration, camera, cell, gripper, "
      "pellet, perception, robot, safety, scanner, tube)",
  };
  EXPECT_EQ(ProblemsOf(text), expected);
}

// robot.as_built: the twin's arm as built, in mm and deg; of a real arm's size, and only for the
// twin.
TEST(CellConfig, TheArmAsBuiltIsReadInSiUnitsAndCheckedForItsSizeAndBackend) {
  std::string text = kMinimal;
  const std::string block =
      "  as_built:\n"
      "    base: {xyz_mm: [0.6, -0.4, 0.3], abc_deg: [0.03, 0, 0]}\n"
      "    joint_offsets_deg: [0.03, -0.04, 0.05, 0, 0, 0.1]\n"
      "    joint_origin_errors_mm:\n"
      "      A2: [-0.3, 0.2, 0.1]\n";
  const std::size_t at = text.find("calibration:");
  const CellConfig cfg = ParseCellConfig(text.substr(0, at) + block + text.substr(at), "t.yaml");
  ASSERT_TRUE(cfg.robot.as_built.has_value());
  const RobotAsBuilt& a = *cfg.robot.as_built;
  EXPECT_NEAR(a.X_BaseRealBase.translation().x(), 0.6e-3, 1e-12);
  EXPECT_NEAR(a.joint_offsets_rad[2], DegToRad(0.05), 1e-12);
  EXPECT_NEAR(a.joint_offsets_rad[5], DegToRad(0.1), 1e-12);
  EXPECT_NEAR(a.joint_origin_errors_m[1].x(), -0.3e-3, 1e-12);
  EXPECT_EQ(a.joint_origin_errors_m[0], Eigen::Vector3d::Zero());
  EXPECT_FALSE(ParseCellConfig(kMinimal, "t.yaml").robot.as_built.has_value());

  // A real robot is as it is built.
  std::string kuka = text.substr(0, at) + block + text.substr(at);
  kuka.replace(kuka.find("robot:\n"), 7, "robot:\n  backend: kuka\n");
  bool named = false;
  for (const std::string& p : ProblemsOf(kuka))
    named |= p.find("robot.as_built") != std::string::npos;
  EXPECT_TRUE(named);
  // Centimetres are a mistake in the file, not an arm; so is a degree at a joint.
  const std::string far = "  as_built:\n    base: {xyz_mm: [30, 0, 0], abc_deg: [0, 0, 0]}\n";
  std::vector<std::string> problems = ProblemsOf(text.substr(0, at) + far + text.substr(at));
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].find("robot.as_built.base: the real base lies 30 mm"), std::string::npos)
      << problems[0];
  const std::string turned = "  as_built:\n    joint_offsets_deg: [0, 2, 0, 0, 0, 0]\n";
  problems = ProblemsOf(text.substr(0, at) + turned + text.substr(at));
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].find("robot.as_built.joint_offsets_deg[1]"), std::string::npos)
      << problems[0];
  const std::string long_link = "  as_built:\n    joint_origin_errors_mm:\n      A3: [6, 0, 0]\n";
  problems = ProblemsOf(text.substr(0, at) + long_link + text.substr(at));
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].find("joint_origin_errors_mm.A3: an error of 6 mm"), std::string::npos)
      << problems[0];
}

TEST(CellConfig, SafetyEnvelopeIsRequiredAndChecked) {
  std::string text = kMinimal;
  text = text.substr(0, text.find("safety:"));
  auto problems = ProblemsOf(text);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0], "test.yaml:1: safety: missing (required)");

  text += "safety:\n  workspace_min_mm: [250, -700, 60]\n  workspace_max_mm: [1300, 700, 550]\n";
  problems = ProblemsOf(text);
  ASSERT_EQ(problems.size(), 2u);
  EXPECT_EQ(problems[0],
            "test.yaml:2: robot.camera_home: the camera home TCP position lies outside the safety "
            "envelope: Z = 600.0 mm is 50.0 mm above the maximum 550.0 mm");
  // Home, too: its flange stands above the envelope's ceiling.
  EXPECT_NE(problems[1].find("robot: the flange at home (800.0, 0.0, 1005.0 mm) lies outside the "
                             "safety envelope: Z = 1005.0 mm"),
            std::string::npos)
      << problems[1];
}

TEST(CellConfig, UnreachableCameraHome) {
  std::string text = kMinimal;
  const std::string home = "[750, 0, 600]";
  text.replace(text.find(home), home.size(), "[1250, 0, 1300]");
  const auto problems = ProblemsOf(text);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].find("test.yaml:2: robot.camera_home: unreachable with X_FlangeTcp: out of "
                             "reach"),
            std::string::npos)
      << problems[0];
}

TEST(CellConfig, ShapesThatAreNotMaps) {
  EXPECT_EQ(ProblemsOf("- robot\n- camera\n"),
            std::vector<std::string>{"test.yaml:1: expected a map of keys, got a list of 2"});
  std::string text = kMinimal;
  text += "pellet: 12\n";
  EXPECT_EQ(ProblemsOf(text),
            std::vector<std::string>{"test.yaml:14: pellet: expected a map of keys, got '12'"});
}

TEST(CellConfig, ValuesThatAreNotValues) {
  std::string text = kMinimal;
  text += "camera:\n  gain_db:\n  exposure_us: .nan\n";
  text += "robot_extra: 1\n";
  text += "scanner:\n  points_per_profile: 640.5\n";
  const std::vector<std::string> expected = {
      "test.yaml:15: camera.gain_db: has no value",
      "test.yaml:16: camera.exposure_us: expected a number, got '.nan'",
      "test.yaml:17: robot_extra: unknown key (known here: boat, calibration, camera, cell, "
      "gripper, pellet, perception, robot, safety, scanner, tube)",
      "test.yaml:19: scanner.points_per_profile: expected a whole number, got '640.5'",
  };
  EXPECT_EQ(ProblemsOf(text), expected);
}

TEST(CellConfig, DuplicateSectionsAreReported) {
  std::string text = kMinimal;
  text += "tube:\n  length_mm: 100\n";
  const auto problems = ProblemsOf(text);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0], "test.yaml:14: tube: given twice (first at line 9)");
}

TEST(CellConfig, BaslerNeedsAWayToFindTheCamera) {
  std::string text = kMinimal;
  text += "camera:\n  backend: basler\n";
  auto problems = ProblemsOf(text);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0],
            "test.yaml:15: camera.backend: basler needs camera.basler.address or "
            "camera.basler.serial to find the camera");
  text += "  basler:\n    address: 10.0.0.20\n";
  EXPECT_TRUE(ProblemsOf(text).empty());
}

TEST(CellConfig, DefaultFileMatchesTheStructDefaults) {
  // The structs' defaults describe the twin cell, as scenes/cell.yaml does; a drift between the
  // two would make a minimal file mean something other than the default one. Poses are required
  // keys and have no meaningful default.
  const CellConfig f = LoadCellConfig(kDefaultConfig);
  const CellConfig d;
  EXPECT_EQ(f.robot.backend, d.robot.backend);
  EXPECT_TRUE(f.robot.home.isApprox(d.robot.home));
  EXPECT_EQ(f.robot.pose_history, d.robot.pose_history);
  EXPECT_DOUBLE_EQ(f.robot.speeds.ptp_fraction, d.robot.speeds.ptp_fraction);
  EXPECT_DOUBLE_EQ(f.robot.speeds.acceleration_fraction, d.robot.speeds.acceleration_fraction);
  EXPECT_DOUBLE_EQ(f.robot.speeds.lin_speed_mps, d.robot.speeds.lin_speed_mps);
  EXPECT_DOUBLE_EQ(f.robot.speeds.scan_speed_mps, d.robot.speeds.scan_speed_mps);
  EXPECT_DOUBLE_EQ(f.robot.speeds.approach_m, d.robot.speeds.approach_m);
  EXPECT_EQ(f.robot.kuka.listen_address, d.robot.kuka.listen_address);
  EXPECT_EQ(f.robot.kuka.port, d.robot.kuka.port);
  EXPECT_EQ(f.robot.kuka.controller_address, d.robot.kuka.controller_address);
  EXPECT_EQ(f.robot.kuka.cycle, d.robot.kuka.cycle);
  EXPECT_EQ(f.robot.kuka.max_late_packets, d.robot.kuka.max_late_packets);
  EXPECT_EQ(f.robot.kuka.command_timeout, d.robot.kuka.command_timeout);
  EXPECT_EQ(f.camera.backend, d.camera.backend);
  EXPECT_EQ(f.camera.exposure, d.camera.exposure);
  EXPECT_DOUBLE_EQ(f.camera.gain_db, d.camera.gain_db);
  EXPECT_EQ(f.camera.trigger, d.camera.trigger);
  EXPECT_EQ(f.camera.intrinsics.width_px, d.camera.intrinsics.width_px);
  EXPECT_EQ(f.camera.intrinsics.height_px, d.camera.intrinsics.height_px);
  EXPECT_DOUBLE_EQ(f.camera.intrinsics.fx_px, d.camera.intrinsics.fx_px);
  EXPECT_DOUBLE_EQ(f.camera.intrinsics.fy_px, d.camera.intrinsics.fy_px);
  EXPECT_DOUBLE_EQ(f.camera.intrinsics.cx_px, d.camera.intrinsics.cx_px);
  EXPECT_DOUBLE_EQ(f.camera.intrinsics.cy_px, d.camera.intrinsics.cy_px);
  EXPECT_EQ(f.camera.intrinsics.distortion, d.camera.intrinsics.distortion);
  EXPECT_EQ(f.camera.basler.address, d.camera.basler.address);
  EXPECT_EQ(f.camera.basler.packet_size_bytes, d.camera.basler.packet_size_bytes);
  EXPECT_EQ(f.camera.basler.inter_packet_delay_ticks, d.camera.basler.inter_packet_delay_ticks);
  EXPECT_EQ(f.camera.basler.timeout, d.camera.basler.timeout);
  EXPECT_EQ(f.scanner.backend, d.scanner.backend);
  EXPECT_EQ(f.scanner.model, d.scanner.model);
  EXPECT_DOUBLE_EQ(f.scanner.profile_rate_hz, d.scanner.profile_rate_hz);
  EXPECT_EQ(f.scanner.points_per_profile, d.scanner.points_per_profile);
  EXPECT_EQ(f.scanner.exposure, d.scanner.exposure);
  EXPECT_EQ(f.calibration.scanner_time_offset, d.calibration.scanner_time_offset);
  EXPECT_DOUBLE_EQ(f.boat.interior_length_m, d.boat.interior_length_m);
  EXPECT_DOUBLE_EQ(f.boat.interior_width_m, d.boat.interior_width_m);
  EXPECT_DOUBLE_EQ(f.boat.wall_height_m, d.boat.wall_height_m);
  EXPECT_DOUBLE_EQ(f.boat.wall_thickness_m, d.boat.wall_thickness_m);
  EXPECT_DOUBLE_EQ(f.pellet.diameter_m, d.pellet.diameter_m);
  EXPECT_DOUBLE_EQ(f.pellet.length_m, d.pellet.length_m);
  EXPECT_DOUBLE_EQ(f.pellet.density_kg_m3, d.pellet.density_kg_m3);
  EXPECT_DOUBLE_EQ(f.tube.inner_diameter_m, d.tube.inner_diameter_m);
  EXPECT_DOUBLE_EQ(f.tube.length_m, d.tube.length_m);
  EXPECT_DOUBLE_EQ(f.tube.mouth_uncertainty_m, d.tube.mouth_uncertainty_m);
  EXPECT_DOUBLE_EQ(f.gripper.cup_diameter_m, d.gripper.cup_diameter_m);
  EXPECT_DOUBLE_EQ(f.gripper.rod_diameter_m, d.gripper.rod_diameter_m);
  EXPECT_EQ(f.perception.fusion, d.perception.fusion);
  EXPECT_FALSE(ReadFile(kDefaultConfig).empty());
}

TEST(CellConfig, FusionIsSwitchedByTrueOrFalseAndNothingElse) {
  EXPECT_FALSE(ParseCellConfig(kMinimal, "test.yaml").perception.fusion);
  std::string text = std::string(kMinimal) + "perception:\n  fusion: true\n";
  EXPECT_TRUE(ParseCellConfig(text, "test.yaml").perception.fusion);
  // Line 15 is the value's.
  EXPECT_EQ(ProblemsOf(std::string(kMinimal) + "perception:\n  fusion: yes\n"),
            std::vector<std::string>{
                "test.yaml:15: perception.fusion: expected true or false, got 'yes'"});
  EXPECT_EQ(ProblemsOf(std::string(kMinimal) + "perception:\n  fusion: \"true\"\n"),
            std::vector<std::string>{
                "test.yaml:15: perception.fusion: expected true or false, got the quoted text "
                "'true' (no quotes)"});
  const std::vector<std::string> typo =
      ProblemsOf(std::string(kMinimal) + "perception:\n  fuson: true\n");
  ASSERT_EQ(typo.size(), 1u);
  EXPECT_NE(typo[0].find("perception.fuson: unknown key (did you mean 'fusion'?)"),
            std::string::npos)
      << typo[0];
}

TEST(CellConfig, AMistakeDoesNotCascadeIntoOtherChecks) {
  // A rate above the model's maximum would also make the default exposure not fit in a period:
  // one mistake, one message.
  std::string text = kMinimal;
  text += "scanner:\n  profile_rate_hz: 5000\n";
  EXPECT_EQ(ProblemsOf(text),
            std::vector<std::string>{"test.yaml:15: scanner.profile_rate_hz: 5000 Hz is above the "
                                     "scanCONTROL2900-50's maximum of 200 Hz"});
  // A wide pellet against the default tube is reported where the file has a line.
  text = kMinimal;
  text += "pellet:\n  diameter_mm: 13.5\n";
  EXPECT_EQ(ProblemsOf(text),
            std::vector<std::string>{"test.yaml:15: pellet.diameter_mm: the tube's inner diameter "
                                     "of 13 mm leaves no clearance for a pellet of diameter 13.5 "
                                     "mm"});
  // A broken tool transform does not also make the camera home look unreachable.
  text = kMinimal;
  const std::string tcp = "X_FlangeTcp: {xyz_mm: [0, 0, 180], abc_deg: [90, 0, 0]}";
  ASSERT_NE(text.find(tcp), std::string::npos);
  text.replace(text.find(tcp), tcp.size(), "X_FlangeTcp: {xyz_mm: [0, 0], abc_deg: [90, 0, 0]}");
  EXPECT_EQ(ProblemsOf(text),
            std::vector<std::string>{"test.yaml:4: calibration.X_FlangeTcp.xyz_mm: expected a list "
                                     "of 3 numbers, got a list of 2"});
}

TEST(CellConfig, PrincipalPointAgainstAGivenImageSize) {
  std::string text = kMinimal;
  text += "camera:\n  intrinsics:\n    width_px: 600\n    height_px: 480\n";
  const std::vector<std::string> expected = {
      "test.yaml:16: camera.intrinsics.width_px: principal point cx = 640 px must lie inside the "
      "image width [0, 600]",
      "test.yaml:17: camera.intrinsics.height_px: principal point cy = 512 px must lie inside the "
      "image height [0, 480]",
  };
  EXPECT_EQ(ProblemsOf(text), expected);
}

TEST(CellConfig, DurationsFinerThanTheirResolution) {
  // Kept as std::chrono::milliseconds: 0.0001 s would silently become 0 ms, 12.4 ms 12 ms.
  std::string text = kMinimal;
  const std::string section = "robot:\n";
  text.insert(text.find(section) + section.size(),
              "  kuka:\n    command_timeout_s: 0.0001\n    cycle_ms: 12.4\n");
  const std::vector<std::string> expected = {
      "test.yaml:3: robot.kuka.command_timeout_s: must be a multiple of 0.001, got 0.0001",
      "test.yaml:4: robot.kuka.cycle_ms: must be a multiple of 1, got 12.4",
  };
  EXPECT_EQ(ProblemsOf(text), expected);
}

TEST(CellConfig, OneDocumentAndNoMergeKeys) {
  std::string text = kMinimal;
  text += "---\nrobot: {backend: fanuc}\n";
  EXPECT_EQ(ProblemsOf(text),
            std::vector<std::string>{"test.yaml:14: a second YAML document (after ---): a cell "
                                     "configuration is one document"});
  text = kMinimal;
  text += "pellet:\n  <<: {diameter_mm: 12}\n";
  EXPECT_EQ(ProblemsOf(text),
            std::vector<std::string>{
                "test.yaml:15: pellet.<<: YAML merge keys are not supported: write the keys out"});
}

// yaml-cpp 0.7's LoadAll loops for ever on a line that starts with a flow indicator: the loader
// must not use it.
TEST(CellConfig, ALineStartingWithACommaIsAnErrorNotAHang) {
  EXPECT_EQ(ProblemsOf(", a\n"),
            std::vector<std::string>{"test.yaml:1: YAML syntax error: nothing could be read from "
                                     "here on (a line starting with ',', ']' or '}'?)"});
  const std::string text = "# comment\n, as the keys say\n" + std::string(kMinimal);
  EXPECT_EQ(ProblemsOf(text).size(), 1u);
  EXPECT_EQ(ProblemsOf(text).at(0).rfind("test.yaml:2: YAML syntax error", 0), 0u)
      << ProblemsOf(text).at(0);
}

TEST(CellConfig, KeysThatAreNotNames) {
  std::string text = kMinimal;
  text += "pellet:\n  [1, 2]: 3\n";
  EXPECT_EQ(ProblemsOf(text),
            std::vector<std::string>{
                "test.yaml:15: pellet: a key must be a plain name, got a list of 2 as a key"});
}

TEST(CellConfig, TaggedStringIsText) {
  std::string text = kMinimal;
  text += "pellet:\n  length_mm: !!str 14\n";
  EXPECT_EQ(ProblemsOf(text), std::vector<std::string>{
                                  "test.yaml:15: pellet.length_mm: expected a number, got '14'"});
}

TEST(CellConfig, DamagedFilesGiveConfigErrorsOnly) {
  // Whatever happens to the file (lines lost, characters changed, truncated), loading ends in a
  // valid configuration or a ConfigError with at least one "file:line:" message - never another
  // exception, a crash or a hang.
  const std::string original = ReadFile(kDefaultConfig);
  ASSERT_FALSE(original.empty());
  std::mt19937_64 rng(17);
  const std::string alphabet = " :-[]{},#\"'\n0123456789.abcxyz_!&*|>%@`";
  int errors = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string text = original;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits && !text.empty(); ++e) {
      const std::size_t at = rng() % text.size();
      switch (rng() % 4) {
        case 0:
          text[at] = alphabet[rng() % alphabet.size()];
          break;
        case 1:
          text.erase(at, 1 + rng() % 40);
          break;
        case 2:
          text.insert(at, 1, alphabet[rng() % alphabet.size()]);
          break;
        default:
          text.resize(at);
          break;
      }
    }
    try {
      ParseCellConfig(text, "damaged.yaml");
    } catch (const ConfigError& e) {
      ++errors;
      ASSERT_FALSE(e.Problems().empty());
      for (const std::string& problem : e.Problems()) {
        ASSERT_EQ(problem.rfind("damaged.yaml:", 0), 0u) << problem;
        ASSERT_TRUE(std::isdigit(static_cast<unsigned char>(problem[13]))) << problem;  // a line
      }
    } catch (const std::exception& e) {
      FAIL() << "trial " << trial << ": " << typeid(e).name() << ": " << e.what() << "\n" << text;
    }
  }
  EXPECT_GT(errors, 1000);  // most damage is noticed
}

}  // namespace
// Settings that each read well but cannot be right, in each class the loader checks for
// plausibility: every one is refused with file:line: key: what, before anything runs.
TEST(CellConfig, ImplausibleSettingsAreRefusedWithTheirKey) {
  const std::string base = ReadFile(kDefaultConfig);
  ASSERT_NO_THROW(ParseCellConfig(base, "cell.yaml"));
  const auto with = [&](const std::string& from, const std::string& to) {
    std::string t = base;
    const std::size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) t.replace(at, from.size(), to);
    return t;
  };
  const std::string home = "home_deg: [0, -90, 90, 0, 90, 0]";
  const std::string camera = "X_FlangeCamera: {xyz_mm: [70, 0, 40]";
  struct Case {
    std::string text;
    std::string key;
    std::string what;
  };
  const std::vector<Case> cases = {
      // Home within the axes' limits, but under the table or out of the envelope.
      {with(home, "home_deg: [0, 10, 90, 0, 90, 0]"), "robot.home_deg", "at home"},
      {with(home, "home_deg: [150, -90, 90, 0, 90, 0]"), "robot.home_deg", "at home"},
      {with(home, "home_deg: [90, -90, 90, 0, 90, 0]"), "robot.home_deg", "outside the safety"},
      // Mounts far from the flange, each of the three.
      {with(camera, "X_FlangeCamera: {xyz_mm: [1e30, 0, 40]"), "calibration.X_FlangeCamera",
       "from the flange: a mount lies within 500 mm of it"},
      {with(camera, "X_FlangeCamera: {xyz_mm: [600, 0, 40]"), "calibration.X_FlangeCamera",
       "601.3 mm from the flange"},
      {with("X_FlangeScanner: {xyz_mm: [-70", "X_FlangeScanner: {xyz_mm: [1000000"),
       "calibration.X_FlangeScanner", "from the flange"},
      {with("X_FlangeTcp: {xyz_mm: [0, 0, 180]", "X_FlangeTcp: {xyz_mm: [0, 0, 5000]"),
       "calibration.X_FlangeTcp", "from the flange"},
      // A sweep whose profiles lie too far apart, or too close.
      {with("profile_rate_hz: 200", "profile_rate_hz: 5"), "robot.speeds.scan_mm_s",
       "spaces the profiles 20 mm apart"},
      {with("scan_mm_s: 100", "scan_mm_s: 0.01"), "robot.speeds.scan_mm_s",
       "spaces the profiles 5e-05 mm apart"},
      // Images the camera and the twin do not have.
      {with("width_px: ", "width_px: 9000 #"), "camera.intrinsics.width_px",
       "must be in [16, 8192]"},
      {with("height_px: ", "height_px: 8 #"), "camera.intrinsics.height_px",
       "must be in [16, 8192]"},
  };
  for (const Case& c : cases) {
    const std::vector<std::string> problems = ProblemsOf(c.text);
    bool found = false;
    for (const std::string& p : problems)
      found = found || (p.find(": " + c.key + ": ") != std::string::npos &&
                        p.find(c.what) != std::string::npos && p.starts_with("test.yaml:"));
    EXPECT_TRUE(found) << c.key << " / " << c.what << ":\n"
                       << (problems.empty() ? std::string("accepted") : problems[0]);
  }
}

TEST(CellConfig, ADeviceAddressNamesOneHost) {
  const std::string site = ReadFile(std::string(BINPICK_SCENES_DIR) + "/site-example.yaml");
  ASSERT_NO_THROW(ParseCellConfig(site, "site.yaml"));
  for (const std::string key :
       {"controller_address: 192.168.1.10", "address: 192.168.1.20", "address: 192.168.1.30"}) {
    for (const std::string bad : {"0.0.0.0", "255.255.255.255", "192.168.1.255", "224.0.0.1",
                                  "239.1.2.3", "0.1.2.3", "192.168.1.0", "250.1.1.1"}) {
      std::string t = site;
      const std::string name = key.substr(0, key.find(':'));
      t.replace(t.find(key), key.size(), name + ": " + bad);
      const std::vector<std::string> problems = ProblemsOf(t);
      ASSERT_FALSE(problems.empty()) << key << " " << bad;
      EXPECT_NE(problems[0].find(name + ": '" + bad + "': "), std::string::npos) << problems[0];
      EXPECT_NE(problems[0].find("give the device's own address"), std::string::npos)
          << problems[0];
    }
  }
  // The PC may listen on every interface: a listen address is not a device's.
  EXPECT_NO_THROW(ParseCellConfig(site, "site.yaml"));
}

}  // namespace binpick::hw

// Edits of a configuration's text (binpick calibrate's output): values set where they are with
// their comments kept, missing keys added under their parents, and files never overwritten.
#include "config_edit.hpp"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>

namespace binpick::control::internal {
namespace {

const char* const kText =
    "# a cell\n"
    "camera:\n"
    "  intrinsics:                 # the lens\n"
    "    fx_px: 1800                # focal length\n"
    "    fy_px: 1800\n"
    "\n"
    "calibration:\n"
    "  X_FlangeCamera: {xyz_mm: [70, 0, 40], abc_deg: [90, 0, 0]}   # optical frame\n"
    "  X_FlangeScanner:\n"
    "    xyz_mm: [-70, 0, 120]\n"
    "    abc_deg: [0, 0, 0]\n"
    "  scanner_time_offset_ms: 0\n"
    "\n"
    "boat:\n"
    "  wall_height_mm: 50\n";

TEST(ConfigEdit, AValueIsSetOnItsLineWithItsCommentKept) {
  const std::string out = SetYamlValue(kText, "camera.intrinsics.fx_px", "1812.4");
  EXPECT_NE(out.find("    fx_px: 1812.4              # focal length\n"), std::string::npos) << out;
  // Nothing else changed.
  EXPECT_EQ(SetYamlValue(out, "camera.intrinsics.fx_px", "1800"), kText);
}

TEST(ConfigEdit, ABlockValueIsReplacedByOneLine) {
  const std::string out =
      SetYamlValue(kText, "calibration.X_FlangeScanner",
                   "{xyz_mm: [-69.2, -1.1, 120.6], abc_deg: [0.3, 0.2, -0.35]}");
  EXPECT_NE(out.find("  X_FlangeScanner: {xyz_mm: [-69.2, -1.1, 120.6], abc_deg: [0.3, 0.2, "
                     "-0.35]}\n  scanner_time_offset_ms: 0\n"),
            std::string::npos)
      << out;
  EXPECT_EQ(out.find("    xyz_mm: [-70, 0, 120]"), std::string::npos);
}

TEST(ConfigEdit, MissingKeysAreAddedUnderTheirParentsWhichAreMadeWhenMissing) {
  std::string out = SetYamlValue(kText, "calibration.residuals.camera", "{rms_px: 0.14}");
  EXPECT_NE(
      out.find("  scanner_time_offset_ms: 0\n  residuals:\n    camera: {rms_px: 0.14}\n\nboat:"),
      std::string::npos)
      << out;
  out = SetYamlValue(out, "calibration.residuals.scanner", "{rms_mm: 0.003}");
  EXPECT_NE(out.find("    camera: {rms_px: 0.14}\n    scanner: {rms_mm: 0.003}\n"),
            std::string::npos)
      << out;
  out = SetYamlValue(out, "camera.intrinsics.cx_px", "646.5");
  EXPECT_NE(out.find("    fy_px: 1800\n    cx_px: 646.5\n"), std::string::npos) << out;
  out = SetYamlValue(out, "pellet.diameter_mm", "12");
  EXPECT_NE(out.find("  wall_height_mm: 50\npellet:\n  diameter_mm: 12\n"), std::string::npos)
      << out;
}

TEST(ConfigEdit, TheDefaultConfigurationEditedStillLoadsWithTheNewValues) {
  std::ifstream in(std::string(BINPICK_SCENES_DIR) + "/cell.yaml");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string out = SetYamlValue(text, "calibration.X_FlangeCamera",
                                 PoseYaml(71.2, -0.8, 41.5, 90.4, -0.3, 0.25));
  out = SetYamlValue(out, "calibration.scanner_time_offset_ms", "3.699");
  out = SetYamlValue(out, "calibration.residuals.hand_eye",
                     RecordYaml({{"reprojection_rms_px", 0.148}, {"views", 30}}));
  const hw::CellConfig cfg = hw::ParseCellConfig(out, "edited.yaml");
  const hw::KukaPose k = hw::ToKuka(cfg.calibration.X_FlangeCamera);
  EXPECT_NEAR(k.x_mm, 71.2, 1e-9);
  EXPECT_NEAR(k.a_deg, 90.4, 1e-9);
  EXPECT_NEAR(k.c_deg, 0.25, 1e-9);
  EXPECT_EQ(cfg.calibration.scanner_time_offset, std::chrono::microseconds(3699));
  // The residuals are checked for shape: a list where a value belongs is refused.
  const std::string bad = SetYamlValue(out, "calibration.residuals.hand_eye", "{views: [1, 2]}");
  try {
    hw::ParseCellConfig(bad, "bad.yaml");
    FAIL() << "a list as a residual was accepted";
  } catch (const ConfigError& e) {
    ASSERT_EQ(e.Problems().size(), 1u);
    EXPECT_NE(e.Problems()[0].find("calibration.residuals.hand_eye.views"), std::string::npos)
        << e.Problems()[0];
  }
}

TEST(ConfigEdit, WindowsLineEndsQuotedKeysQuotedHashesAndBlockListsAreHandled) {
  const std::string text =
      "\xEF\xBB\xBF"
      "cell:\r\n"
      "  name: \"cell #2\"   # the name\r\n"
      "camera:\r\n"
      "  \"intrinsics\" :\r\n"
      "    distortion:\r\n"
      "    - 0\r\n"
      "    - 0\r\n"
      "    fx_px: 1800\r\n";
  std::string out = SetYamlValue(text, "camera.intrinsics.distortion", "[-0.06, 0.04, 0, 0, 0]");
  out = SetYamlValue(out, "cell.name", "\"cell #3\"");
  EXPECT_EQ(out,
            "\xEF\xBB\xBF"
            "cell:\r\n"
            "  name: \"cell #3\"   # the name\r\n"
            "camera:\r\n"
            "  \"intrinsics\" :\r\n"
            "    distortion: [-0.06, 0.04, 0, 0, 0]\r\n"
            "    fx_px: 1800\r\n");
}

TEST(ConfigEdit, AParentHoldingAValueIsAnErrorNamingItsLine) {
  try {
    SetYamlValue(kText, "boat.wall_height_mm.inner", "1");
    FAIL() << "an edit under a value was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 15"), std::string::npos) << e.what();
  }
}

TEST(ConfigEdit, AnExistingFileIsNeverOverwritten) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("binpick_edit_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path file = dir / "new.yaml";
  WriteNewFile(file, "a: 1\n");
  EXPECT_THROW(WriteNewFile(file, "a: 2\n"), Error);
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "a: 1");
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace binpick::control::internal

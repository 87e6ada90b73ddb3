// binpick calibrate on the twin as built (scenes/cell-as-built.yaml: the camera and the scanner
// mounted off the nominal values, its own lens, the scanner's clock 3.7 ms ahead), starting from
// the nominal scenes/cell.yaml, in a site's order: each result within the issue's tolerances of
// the truth, written into a new configuration that loads; and bad data refused with a message.
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>

namespace binpick::control {
namespace {

const std::string kNominal = std::string(BINPICK_SCENES_DIR) + "/cell.yaml";
// The twin as built with its sensors' errors, but an arm as drawn: the tolerances are what the
// calibrations must recover when the robot's poses are true. (With scenes/cell-as-built.yaml's arm
// the hand-eye and scanner calibrations take up part of its errors; ci/calibrate-twin says how
// much remains.)
const std::string kAsBuilt = std::string(BINPICK_SCENES_DIR) + "/cell-as-built.yaml";

class CalibrateCommand : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ =
        std::filesystem::temp_directory_path() / ("binpick_calibrate_" + std::to_string(getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    std::ifstream in(kAsBuilt);
    std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    const std::size_t from = text.find("\n  as_built:\n");
    ASSERT_NE(from, std::string::npos) << kAsBuilt << " has no robot.as_built";
    std::size_t to = from + 1;
    do {  // to the next key of the robot's section (two spaces in)
      to = text.find('\n', to) + 1;
    } while (to < text.size() && (text.compare(to, 3, "   ") == 0 || text[to] == '#' ||
                                  text.compare(to, 3, "  #") == 0));
    text.erase(from + 1, to - from - 1);
    std::ofstream(Truth()) << text;
    ASSERT_FALSE(hw::LoadCellConfig(Truth()).robot.as_built.has_value());
  }
  static std::string Truth() { return (dir_ / "sensors_as_built.yaml").string(); }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }

  // Runs one step from `config`; returns its calibration.json.
  static nlohmann::json Step(const std::string& kind, const std::string& config,
                             const std::string& name, std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {"calibrate",    kind,    "--config", config,
                                     "--twin-truth", Truth(), "--out",    (dir_ / name).string()};
    args.insert(args.end(), extra.begin(), extra.end());
    std::ostringstream out, err;
    const int code = RunCli(args, out, err);
    std::printf("%s", out.str().c_str());
    EXPECT_EQ(code, 0) << err.str();
    std::ifstream in(dir_ / name / "calibration.json");
    return nlohmann::json::parse(in);
  }
  static std::string Written(const std::string& name) {
    return (dir_ / name / "cell.calibrated.yaml").string();
  }
  static std::filesystem::path dir_;
};
std::filesystem::path CalibrateCommand::dir_;

TEST_F(CalibrateCommand, EachStepFindsTheTwinAsBuiltWithinTheTolerances) {
  const hw::CellConfig truth = hw::LoadCellConfig(Truth());

  const nlohmann::json camera = Step("camera", kNominal, "camera", {"--views", "60"});
  const hw::CellConfig c1 = hw::LoadCellConfig(Written("camera"));
  EXPECT_LT(std::abs(c1.camera.intrinsics.fx_px / truth.camera.intrinsics.fx_px - 1), 0.005);
  EXPECT_LT(std::abs(c1.camera.intrinsics.fy_px / truth.camera.intrinsics.fy_px - 1), 0.005);
  EXPECT_LT(camera["error_against_truth"]["principal_point_px"].get<double>(), 1.0);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "camera" / "camera_residuals.png"));

  Step("hand-eye", Written("camera"), "hand-eye", {"--views", "30"});
  const hw::CellConfig c2 = hw::LoadCellConfig(Written("hand-eye"));
  const hw::Pose& X = c2.calibration.X_FlangeCamera;
  const hw::Pose& T = truth.calibration.X_FlangeCamera;
  EXPECT_LT((X.translation() - T.translation()).norm(), 0.5e-3);
  EXPECT_LT(hw::RadToDeg(Eigen::AngleAxisd(X.linear().transpose() * T.linear()).angle()), 0.1);
  // The intrinsics of the camera step came through.
  EXPECT_EQ(c2.camera.intrinsics.fx_px, c1.camera.intrinsics.fx_px);

  Step("scanner", Written("hand-eye"), "scanner-1");
  Step("time-offset", Written("scanner-1"), "time-offset");
  const hw::CellConfig c4 = hw::LoadCellConfig(Written("time-offset"));
  const double offset_ms =
      std::chrono::duration<double, std::milli>(c4.calibration.scanner_time_offset).count();
  EXPECT_NEAR(offset_ms, 3.7, 1.0);

  Step("scanner", Written("time-offset"), "scanner-2");
  const hw::CellConfig c5 = hw::LoadCellConfig(Written("scanner-2"));
  const hw::Pose& S = c5.calibration.X_FlangeScanner;
  const hw::Pose& ST = truth.calibration.X_FlangeScanner;
  EXPECT_LT((S.translation() - ST.translation()).norm(), 0.2e-3);
  EXPECT_LT(hw::RadToDeg(Eigen::AngleAxisd(S.linear().transpose() * ST.linear()).angle()), 0.1);
  // Everything earlier is still in the last file.
  EXPECT_EQ(c5.calibration.X_FlangeCamera.matrix(), c2.calibration.X_FlangeCamera.matrix());
  EXPECT_EQ(c5.calibration.scanner_time_offset, c4.calibration.scanner_time_offset);

  // Solving the recording again gives the same, into a new file; an existing one is refused.
  std::ostringstream out, err;
  const std::string again = (dir_ / "again.yaml").string();
  ASSERT_EQ(RunCli({"calibrate", "hand-eye", "--config", Written("camera"), "--from",
                    (dir_ / "hand-eye").string(), "--write", again},
                   out, err),
            0)
      << err.str();
  EXPECT_EQ(hw::LoadCellConfig(again).calibration.X_FlangeCamera.matrix(), X.matrix());
  std::ostringstream out2, err2;
  EXPECT_EQ(RunCli({"calibrate", "hand-eye", "--config", Written("camera"), "--from",
                    (dir_ / "hand-eye").string(), "--write", again},
                   out2, err2),
            1);
  EXPECT_NE(err2.str().find("exists already"), std::string::npos) << err2.str();
}

TEST_F(CalibrateCommand, TooFewViewsAndATargetNotFoundAreRefusedWithAMessage) {
  {
    std::ostringstream out, err;
    EXPECT_EQ(RunCli({"calibrate", "camera", "--config", kNominal, "--twin-truth", Truth(),
                      "--views", "4", "--out", (dir_ / "few").string()},
                     out, err),
              1);
    EXPECT_NE(err.str().find("4 of 4 views show the board"), std::string::npos) << err.str();
    EXPECT_NE(err.str().find("8 views of the whole board are needed"), std::string::npos)
        << err.str();
    EXPECT_FALSE(std::filesystem::exists(dir_ / "few" / "cell.calibrated.yaml"));
  }
  {
    // The board is not where the robot looks: 300 mm beside it.
    std::ostringstream out, err;
    EXPECT_EQ(
        RunCli({"calibrate", "hand-eye", "--config", kNominal, "--twin-truth", Truth(), "--views",
                "6", "--twin-target-offset-mm", "0", "300", "0", "--out", (dir_ / "away").string()},
               out, err),
        1);
    EXPECT_NE(err.str().find("0 of"), std::string::npos) << err.str();
    EXPECT_NE(err.str().find("without it"), std::string::npos) << err.str();
  }
}

TEST_F(CalibrateCommand, ARecordingThatIsNotThereIsNamed) {
  std::ostringstream out, err;
  EXPECT_EQ(
      RunCli({"calibrate", "scanner", "--config", kNominal, "--from", (dir_ / "nothing").string()},
             out, err),
      1);
  EXPECT_NE(err.str().find("is not a folder"), std::string::npos) << err.str();
}

}  // namespace
}  // namespace binpick::control

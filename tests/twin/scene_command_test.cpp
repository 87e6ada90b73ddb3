#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <binpick/control/cli.hpp>

namespace binpick::control {
namespace {

TEST(SceneCommand, WritesGroundTruthPictureAndScene) {
  const auto out = std::filesystem::temp_directory_path() / "binpick_scene_command_test";
  std::filesystem::remove_all(out);
  std::ostringstream stdout_text;
  std::ostringstream stderr_text;
  const int code = RunCli({"scene", "--pellets", "12", "--seed", "3", "--layers", "1", "--config",
                           std::string(BINPICK_SCENES_DIR) + "/cell.yaml", "--out", out.string()},
                          stdout_text, stderr_text);
  ASSERT_EQ(code, kExitOk) << stderr_text.str();
  EXPECT_NE(stdout_text.str().find("12 pellets, seed 3: settled in"), std::string::npos)
      << stdout_text.str();
  EXPECT_NE(stderr_text.str().find("settling:"), std::string::npos);  // progress

  std::ifstream f(out / "ground_truth.json");
  const nlohmann::json truth = nlohmann::json::parse(f);
  EXPECT_EQ(truth["seed"], 3);
  EXPECT_DOUBLE_EQ(truth["pellet"]["diameter_mm"].get<double>(), 12.0);
  ASSERT_EQ(truth["pellets"].size(), 12u);
  for (const auto& p : truth["pellets"]) {
    ASSERT_EQ(p["position_mm"].size(), 3u);
    // Inside the boat interior (centre 750, 0, 100 mm; 270 x 150 mm), above its floor.
    EXPECT_NEAR(p["position_mm"][0].get<double>(), 750.0, 135.0);
    EXPECT_NEAR(p["position_mm"][1].get<double>(), 0.0, 75.0);
    EXPECT_GT(p["position_mm"][2].get<double>(), 100.0);
    const double ax = p["axis"][0], ay = p["axis"][1], az = p["axis"][2];
    EXPECT_NEAR(ax * ax + ay * ay + az * az, 1.0, 1e-9);
    EXPECT_TRUE(p["inside_boat"].get<bool>());
  }
  // The picture is a PNG of the boat at 0.5 mm per pixel.
  std::ifstream png(out / "overview.png", std::ios::binary);
  char magic[8] = {};
  png.read(magic, 8);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  EXPECT_TRUE(std::filesystem::exists(out / "scene.xml"));
  std::filesystem::remove_all(out);
}

TEST(SceneCommand, BadOptionsAreUsageErrors) {
  std::ostringstream o;
  std::ostringstream e;
  EXPECT_EQ(RunCli({"scene", "--pellets", "0", "--out", "/tmp/x"}, o, e), kExitUsage);
  EXPECT_EQ(RunCli({"scene", "--layers", "4", "--out", "/tmp/x"}, o, e), kExitUsage);
  EXPECT_EQ(RunCli({"scene", "--pellets", "5"}, o, e), kExitUsage);  // --out is required
}

}  // namespace
}  // namespace binpick::control

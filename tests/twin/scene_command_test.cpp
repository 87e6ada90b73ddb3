#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <binpick/control/cli.hpp>

namespace binpick::control {
namespace {

TEST(SceneCommand, WritesGroundTruthPictureAndScene) {
  const auto out = std::filesystem::temp_directory_path() /
                   ("binpick_scene_command_test_" + std::to_string(::getpid()));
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
  EXPECT_TRUE(truth["settled"].get<bool>());
  // The pictures: the rendered overview (1280 x 960), and the class map of the boat
  // (276 x 156 mm outside) at 0.5 mm per pixel.
  auto png_size = [&](const char* name) {
    std::ifstream png(out / name, std::ios::binary);
    unsigned char header[24] = {};
    png.read(reinterpret_cast<char*>(header), sizeof header);
    EXPECT_EQ(std::string(reinterpret_cast<char*>(header) + 1, 3), "PNG") << name;
    auto be32 = [&](int at) {
      return (header[at] << 24) | (header[at + 1] << 16) | (header[at + 2] << 8) | header[at + 3];
    };
    return std::pair<int, int>(be32(16), be32(20));
  };
  EXPECT_EQ(png_size("overview.png"), std::pair(1280, 960));
  EXPECT_EQ(png_size("classes.png"), std::pair(552, 312));
  // The scene is the settled pile: the pellets are where the ground truth says.
  std::ifstream xml(out / "scene.xml");
  const std::string scene((std::istreambuf_iterator<char>(xml)), std::istreambuf_iterator<char>());
  EXPECT_NE(scene.find("<body name=\"pellet_11\""), std::string::npos);
  char first_pos[64];
  std::snprintf(first_pos, sizeof first_pos, "pos=\"%.6g",
                truth["pellets"][0]["position_mm"][0].get<double>() * 1e-3);
  EXPECT_NE(scene.find(std::string(first_pos).substr(0, 11)), std::string::npos) << first_pos;
  std::filesystem::remove_all(out);
}

TEST(SceneCommand, UnwritableOutputFolderFailsBeforeSimulating) {
  std::ostringstream o;
  std::ostringstream e;
  EXPECT_EQ(RunCli({"scene", "--pellets", "5", "--out", "/proc/binpick_cannot_be_here"}, o, e),
            kExitFailure);
  EXPECT_NE(e.str().find("cannot make the output folder /proc/binpick_cannot_be_here"),
            std::string::npos)
      << e.str();
  EXPECT_EQ(e.str().find("settling"), std::string::npos);  // nothing was simulated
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

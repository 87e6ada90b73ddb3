// binpick scan end to end: the files it writes, and a cloud that lies on the pile the ground
// truth describes.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/perception/cloud.hpp>

#include "test_config.hpp"

namespace binpick::control {
namespace {

// Distance from a point of the boat frame to the nearest surface the scanner could see: the
// boat's floor and inner walls, the table around it, or a pellet of the ground truth, m.
double DistanceToScene(const Eigen::Vector3d& q, const hw::CellConfig& cfg,
                       const nlohmann::json& truth) {
  const double L = cfg.boat.interior_length_m / 2;
  const double W = cfg.boat.interior_width_m / 2;
  double best = 1e9;
  if (std::abs(q.x()) <= L && std::abs(q.y()) <= W) best = std::abs(q.z());
  if (std::abs(q.x()) > L || std::abs(q.y()) > W)
    best = std::min(best, std::abs(q.z() + cfg.boat.wall_thickness_m));  // table
  if (q.z() <= cfg.boat.wall_height_m) {
    best = std::min(best, std::abs(std::abs(q.x()) - L));
    best = std::min(best, std::abs(std::abs(q.y()) - W));
  }
  const double r = cfg.pellet.diameter_m / 2;
  const double h = cfg.pellet.length_m / 2;
  const hw::Pose X_BoatBase = cfg.boat.X_BaseBoat.inverse();
  for (const auto& p : truth["pellets"]) {
    const Eigen::Vector3d c =
        X_BoatBase *
        (Eigen::Vector3d(p["position_mm"][0], p["position_mm"][1], p["position_mm"][2]) * 1e-3);
    const Eigen::Vector3d axis =
        X_BoatBase.linear() * Eigen::Vector3d(p["axis"][0], p["axis"][1], p["axis"][2]);
    const Eigen::Vector3d d = q - c;
    const double a = std::abs(d.dot(axis));
    const double rho = (d - d.dot(axis) * axis).norm();
    double dist = 0.0;
    if (a <= h && rho <= r) {
      dist = std::min(r - rho, h - a);
    } else if (a <= h) {
      dist = rho - r;
    } else if (rho <= r) {
      dist = a - h;
    } else {
      dist = std::hypot(rho - r, a - h);
    }
    best = std::min(best, dist);
  }
  return best;
}

TEST(ScanCommand, WritesTheScanAndItsCloudLiesOnThePile) {
  const auto out = std::filesystem::temp_directory_path() /
                   ("binpick_scan_command_test_" + std::to_string(::getpid()));
  std::filesystem::remove_all(out);
  const std::string config = std::string(BINPICK_SCENES_DIR) + "/cell.yaml";
  std::ostringstream stdout_text;
  std::ostringstream stderr_text;
  const int code = RunCli({"scan", "--pellets", "15", "--seed", "2", "--layers", "2", "--config",
                           config, "--out", out.string()},
                          stdout_text, stderr_text);
  ASSERT_EQ(code, kExitOk) << stderr_text.str();
  EXPECT_NE(stdout_text.str().find("scan of 15 pellets, seed 2:"), std::string::npos)
      << stdout_text.str();
  EXPECT_NE(stderr_text.str().find("lane 1/"), std::string::npos);  // progress

  std::ifstream summary_file(out / "scan.json");
  const nlohmann::json summary = nlohmann::json::parse(summary_file);
  std::ifstream truth_file(out / "ground_truth.json");
  const nlohmann::json truth = nlohmann::json::parse(truth_file);
  ASSERT_EQ(truth["pellets"].size(), 15u);
  EXPECT_EQ(summary["image"]["width_px"], 1280);
  EXPECT_GT(summary["lanes"].size(), 2u);
  EXPECT_EQ(summary["profiles_lost"], 0);
  EXPECT_EQ(summary["profiles_without_pose"], 0);

  // The raw profiles are all there, at the configured rate and point count.
  const std::vector<hw::Profile> profiles = perception::ReadProfiles(out / "profiles.bin");
  EXPECT_EQ(profiles.size(), summary["profiles"].get<std::size_t>());
  ASSERT_FALSE(profiles.empty());
  EXPECT_EQ(profiles[0].points.size(), 1280u);
  // Every profile taken on a sweep is assembled: the configured rate times each sweep's time.
  double expected = 0.0;
  for (const auto& lane : summary["lanes"]) {
    expected += (lane["sweep_end_ns"].get<double>() - lane["sweep_begin_ns"].get<double>()) * 1e-9 *
                summary["scanner"]["profile_rate_hz"].get<double>();
  }
  EXPECT_NEAR(summary["profiles_assembled"].get<double>(), expected,
              1.0 * static_cast<double>(summary["lanes"].size()));

  // The cloud: as many points as announced, each on a surface of the scene (the pile as the
  // ground truth has it), within the depth noise and the raw grid.
  std::ifstream ply(out / "cloud.ply", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(ply)), std::istreambuf_iterator<char>());
  const std::size_t body = bytes.find("end_header\n") + 11;
  const std::size_t n = summary["cloud_points"];
  ASSERT_EQ(bytes.size() - body, n * 14u);
  ASSERT_GT(n, 500000u);
  const hw::CellConfig cfg = hw::LoadCellConfig(config);
  const hw::Pose X_BoatBase = cfg.boat.X_BaseBoat.inverse();
  int checked = 0;
  int on_surface = 0;
  double worst_m = 0.0;
  int pellet_points = 0;
  for (std::size_t i = 0; i < n; i += 97) {
    float xyz[3];
    std::memcpy(xyz, bytes.data() + body + i * 14, sizeof xyz);
    const Eigen::Vector3d q = X_BoatBase * (Eigen::Vector3d(xyz[0], xyz[1], xyz[2]) * 1e-3);
    const double d = DistanceToScene(q, cfg, truth);
    ++checked;
    on_surface += d < 0.1e-3;
    worst_m = std::max(worst_m, d);
    pellet_points += q.z() > 1e-3;
  }
  std::printf(
      "%d cloud points checked: %d within 0.1 mm of the scene, worst %.3f mm; %d above "
      "the floor\n",
      checked, on_surface, worst_m * 1e3, pellet_points);
  EXPECT_GT(on_surface, 0.999 * checked);
  EXPECT_LT(worst_m, 0.3e-3);
  EXPECT_GT(pellet_points, 100);

  // Perception on the saved scan finds the pellets of the ground truth.
  ASSERT_EQ(RunCli({"detect", "--config", config, "--in", out.string()}, stdout_text, stderr_text),
            kExitOk)
      << stderr_text.str();
  std::ifstream detections_file(out / "detections.json");
  const nlohmann::json detections = nlohmann::json::parse(detections_file);
  int near_truth = 0;
  for (const auto& d : detections["detections"]) {
    for (const auto& p : truth["pellets"]) {
      const double e =
          std::hypot(d["position_mm"][0].get<double>() - p["position_mm"][0].get<double>(),
                     d["position_mm"][1].get<double>() - p["position_mm"][1].get<double>(),
                     d["position_mm"][2].get<double>() - p["position_mm"][2].get<double>());
      near_truth += e < 1.2;
    }
  }
  EXPECT_GE(detections["detections"].size(), 12u);
  EXPECT_EQ(near_truth, static_cast<int>(detections["detections"].size()))
      << "every detection within 0.1 diameter of a pellet";
  EXPECT_TRUE(std::filesystem::exists(out / "detections.png"));

  // The same seed gives the same scan and the same image, to the byte.
  const auto again = out / "again";
  ASSERT_EQ(RunCli({"scan", "--pellets", "15", "--seed", "2", "--layers", "2", "--config", config,
                    "--out", again.string()},
                   stdout_text, stderr_text),
            kExitOk)
      << stderr_text.str();
  auto read = [](const std::filesystem::path& f) {
    std::ifstream in(f, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  for (const char* file : {"profiles.bin", "image.png", "cloud.ply", "poses.csv"}) {
    EXPECT_TRUE(read(out / file) == read(again / file)) << file << " differs between two runs";
  }
  std::filesystem::remove_all(out);
}

// The scan sweeps along the base's x: a boat turned on the table is refused, not scanned askew.
TEST(ScanCommand, ABoatTurnedOnTheTableIsRefused) {
  const std::string config = std::string(BINPICK_SCENES_DIR) + "/cell.yaml";
  std::ifstream in(config);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string from = "X_BaseBoat: {xyz_mm: [750, 0, 100], abc_deg: [0, 0, 0]}";
  const std::size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, from.size(), "X_BaseBoat: {xyz_mm: [750, 0, 100], abc_deg: [20, 0, 0]}");
  const auto dir = std::filesystem::temp_directory_path() /
                   ("binpick_turned_boat_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "cell.yaml") << text;
  std::ostringstream o;
  std::ostringstream e;
  EXPECT_EQ(RunCli({"scan", "--pellets", "5", "--config", (dir / "cell.yaml").string(), "--out",
                    (dir / "scan").string()},
                   o, e),
            kExitFailure);
  EXPECT_NE(e.str().find("the boat's length is turned 20"), std::string::npos) << e.str();
  std::filesystem::remove_all(dir);
}

TEST(EvalPerceptionCommand, ReportsTheMetricsOfREFERENCE) {
  const auto out = std::filesystem::temp_directory_path() /
                   ("binpick_eval_command_test_" + std::to_string(::getpid()));
  std::ostringstream o;
  std::ostringstream e;
  ASSERT_EQ(
      RunCli({"eval-perception", "--scenes", "1", "--seed", "4", "--pellets", "25", "--layers", "2",
              "--config", std::string(BINPICK_SCENES_DIR) + "/cell.yaml", "--out", out.string()},
             o, e),
      kExitOk)
      << e.str();
  EXPECT_NE(o.str().find("recall"), std::string::npos) << o.str();
  std::ifstream f(out / "eval_perception.json");
  const nlohmann::json report = nlohmann::json::parse(f);
  EXPECT_GT(report["half_visible_pellets"].get<int>(), 15);
  EXPECT_GT(report["recall"].get<double>(), 0.9);
  EXPECT_GT(report["precision"].get<double>(), 0.9);
  EXPECT_LT(report["position_error_mm"]["median"].get<double>(), 0.5);
  EXPECT_LT(report["axis_error_deg"]["median"].get<double>(), 1.5);
  ASSERT_EQ(report["per_scene"].size(), 1u);
  EXPECT_EQ(report["per_scene"][0]["pellets"], 25);
  EXPECT_FALSE(report["fusion"].get<bool>());  // scenes/cell.yaml's perception.fusion
  std::filesystem::remove_all(out);
  std::ostringstream o2;
  std::ostringstream e2;
  EXPECT_EQ(RunCli({"eval-perception", "--min-pellets", "50", "--max-pellets", "40"}, o2, e2),
            kExitUsage)
      << e2.str();
}

TEST(EvalPerceptionCommand, TheFusionFlagsStandOverTheConfiguration) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("binpick_eval_fusion_test_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  const std::string on = binpick::test::WriteConfigWithFusion(dir / "fusion.yaml").string();
  const std::string off = std::string(BINPICK_SCENES_DIR) + "/cell.yaml";
  // What the headline figures were scored with: each config, with and without a flag.
  const auto fused = [&](const std::string& config, const std::string& flag) {
    std::vector<std::string> args = {
        "eval-perception", "--scenes", "1",     "--pellets",           "5", "--layers", "1",
        "--config",        config,     "--out", (dir / "out").string()};
    if (!flag.empty()) args.push_back(flag);
    std::ostringstream o;
    std::ostringstream e;
    EXPECT_EQ(RunCli(args, o, e), kExitOk) << e.str();
    std::ifstream f(dir / "out" / "eval_perception.json");
    return nlohmann::json::parse(f)["fusion"].get<bool>();
  };
  EXPECT_TRUE(fused(on, ""));
  EXPECT_FALSE(fused(on, "--no-fusion"));
  EXPECT_TRUE(fused(off, "--fusion"));
  std::ostringstream o;
  std::ostringstream e;
  EXPECT_EQ(RunCli({"eval-perception", "--fusion", "--no-fusion"}, o, e), kExitUsage);
  EXPECT_NE(e.str().find("give one, not both"), std::string::npos) << e.str();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace binpick::control

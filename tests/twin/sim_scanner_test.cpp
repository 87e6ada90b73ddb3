// The twin's laser scanner against geometry with known answers: a flat floor, a pellet's edge,
// the measuring range, and a sweep on the moving robot.
#include <cmath>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_robot.hpp>
#include <binpick/twin/sim_scanner.hpp>

#include "test_config.hpp"

namespace binpick::twin {
namespace {

using test::Config;

constexpr double kScale = 0.002e-3;  // the 2900-50's raw unit, m
constexpr double kOffset = 95e-3;

// The scanner looking straight down (its z along base -z) from a point of the boat frame, mm.
hw::Pose ScannerAt(double x, double y, double height) {
  return Config().boat.X_BaseBoat * hw::FromKuka({x, y, height, 0, 0, 180});
}

std::vector<hw::ProfilePoint> ValidPoints(const std::vector<hw::ProfilePoint>& points) {
  std::vector<hw::ProfilePoint> out;
  for (const hw::ProfilePoint& p : points)
    if (p.Valid()) out.push_back(p);
  return out;
}

TEST(LaserProfiler, FlatFloorAtAKnownDistanceIsWithinTheNoise) {
  const CellWorld world(Config(), {});
  const LaserProfiler laser(world, LaserOptions{}, 1280, kScale, kOffset);
  std::mt19937_64 rng(5);
  std::vector<double> z;
  double intensity = 0.0;
  double x_min = 1.0;
  double x_max = -1.0;
  for (int k = 0; k < 10; ++k) {
    const auto points = laser.Measure(ScannerAt(0, 2.0 * k, 95.0), 1e-3, rng);
    const auto valid = ValidPoints(points);
    ASSERT_EQ(valid.size(), 1280u) << "every point sees the metal floor square-on";
    for (const hw::ProfilePoint& p : valid) {
      z.push_back(p.z_m);
      intensity = p.intensity;
      x_min = std::min(x_min, static_cast<double>(p.x_m));
      x_max = std::max(x_max, static_cast<double>(p.x_m));
    }
  }
  const double n = static_cast<double>(z.size());
  const double mean = std::accumulate(z.begin(), z.end(), 0.0) / n;
  double var = 0.0;
  for (const double v : z) var += (v - mean) * (v - mean);
  const double sigma = std::sqrt(var / (n - 1));
  // The configured noise at this intensity, plus the raw grid's rounding (k^2 / 12).
  const double expected =
      std::sqrt(std::pow(laser.DepthSigma(intensity), 2) + kScale * kScale / 12.0);
  std::printf("floor at 95 mm: mean %.4f mm, sigma %.2f um (expected %.2f um), intensity %.0f\n",
              mean * 1e3, sigma * 1e6, expected * 1e6, intensity);
  EXPECT_NEAR(mean, 0.095, 4.0 * expected / std::sqrt(n) + 0.5e-6);
  EXPECT_NEAR(sigma, expected, 0.1 * expected);
  // The line is as long as the fan makes it at 95 mm: 42 + (95 - 70) * 16 / 50 = 50 mm.
  EXPECT_NEAR(x_max - x_min, 0.050, 0.1e-3);
  EXPECT_NEAR(x_max + x_min, 0.0, 0.1e-3);
}

TEST(LaserProfiler, OutsideTheMeasuringRangeProfilesAreEmpty) {
  const CellWorld world(Config(), {});
  const LaserProfiler laser(world, LaserOptions{}, 1280, kScale, kOffset);
  std::mt19937_64 rng(5);
  EXPECT_TRUE(ValidPoints(laser.Measure(ScannerAt(0, 0, 300.0), 1e-3, rng)).empty()) << "too far";
  EXPECT_TRUE(ValidPoints(laser.Measure(ScannerAt(0, 0, 40.0), 1e-3, rng)).empty()) << "too near";
  EXPECT_EQ(ValidPoints(laser.Measure(ScannerAt(0, 0, 118.0), 1e-3, rng)).size(), 1280u);
}

// A pellet standing on the floor is a 14 mm step. The receiver looks at the laser line from the
// side (triangulation): just beyond the pellet's edge it cannot see the floor. The shadow is
// height * baseline / distance wide.
TEST(LaserProfiler, AStepEdgeCastsTheShadowTheTriangulationPredicts) {
  const double h = Config().pellet.length_m;
  const double r = Config().pellet.diameter_m / 2;
  const CellWorld world(Config(),
                        {Config().boat.X_BaseBoat * hw::FromKuka({0, 0, h / 2 * 1e3, 0, 0, 0})});
  const LaserProfiler laser(world, LaserOptions{}, 1280, kScale, kOffset);
  std::mt19937_64 rng(5);
  const double step_mm = 0.02;
  int shadowed = 0;
  int on_floor = 0;
  for (double y = -25.0; y <= 25.0; y += step_mm) {
    if (std::abs(y) <= r * 1e3 + 0.05) continue;  // the centre ray meets the pellet's top
    const auto points = laser.Measure(ScannerAt(0, y, 95.0), 1e-3, rng);
    const hw::ProfilePoint& centre = points[640];
    ++on_floor;
    shadowed += !centre.Valid();
  }
  const double baseline = laser.Receiver().y();
  const double expected_mm = h * baseline / 0.095 * 1e3;
  const double measured_mm = shadowed * step_mm;
  std::printf("shadow behind a %.0f mm step: %.2f mm (triangulation: %.2f mm)\n", h * 1e3,
              measured_mm, expected_mm);
  EXPECT_GT(on_floor, 1000);
  EXPECT_NEAR(measured_mm, expected_mm, 2 * step_mm + 0.02);
}

TEST(LaserProfiler, BlackPelletsReturnWeakerAndDropOutAtGrazingAngles) {
  // A pellet lying across the line: its curved side turns from square-on at the top to grazing
  // at the flanks.
  const double r = Config().pellet.diameter_m / 2;
  const CellWorld world(Config(),
                        {Config().boat.X_BaseBoat * hw::FromKuka({0, 0, r * 1e3, 90, 90, 0})});
  const LaserProfiler laser(world, LaserOptions{}, 1280, kScale, kOffset);
  std::mt19937_64 rng(5);
  int top_valid = 0;
  int top_total = 0;
  int flank_valid = 0;
  int flank_total = 0;
  double floor_intensity = 0.0;
  double top_intensity = 0.0;
  for (int k = 0; k < 20; ++k) {
    // The pellet's axis is along boat y; the laser line (sensor x) runs along boat x, across it.
    const auto points = laser.Measure(ScannerAt(0, 0.1 * k, 95.0), 1e-3, rng);
    for (std::size_t i = 0; i < points.size(); ++i) {
      // Where the ray would meet the pellet's side: its x across the line at the pellet's top.
      const double phi_x = (static_cast<double>(i) + 0.5) / 1280.0 - 0.5;  // -0.5 .. 0.5
      const double x_at_top = phi_x * (0.042 + (0.095 - 2 * r - 0.070) * 0.32);
      const double s = std::abs(x_at_top) / r;  // 0 at the top, 1 at the flank
      if (s < 0.3) {
        ++top_total;
        top_valid += points[i].Valid();
        if (points[i].Valid()) top_intensity = points[i].intensity;
      } else if (s > 0.95 && s < 1.0) {
        ++flank_total;
        flank_valid += points[i].Valid();
      } else if (s > 2.0 && points[i].Valid()) {
        floor_intensity = points[i].intensity;
      }
    }
  }
  std::printf(
      "lying pellet: top %d/%d valid (intensity %.0f), flanks %d/%d, floor intensity %.0f\n",
      top_valid, top_total, top_intensity, flank_valid, flank_total, floor_intensity);
  ASSERT_GT(top_total, 100);
  ASSERT_GT(flank_total, 10);
  EXPECT_GT(floor_intensity, 5 * top_intensity) << "black ceramic returns far less than metal";
  EXPECT_GT(top_valid, 0.9 * top_total);
  EXPECT_LT(flank_valid, 0.5 * flank_total) << "grazing returns on black are mostly lost";
}

TEST(LaserProfiler, TheSameSeedGivesTheSameScan) {
  PileOptions pile;
  pile.pellets = 20;
  pile.seed = 4;
  const CellWorld world = CellWorld::DropPile(Config(), pile);
  const LaserProfiler laser(world, LaserOptions{}, 1280, kScale, kOffset);
  auto sweep = [&](std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<hw::ProfilePoint> all;
    for (int k = 0; k < 50; ++k) {
      const auto points = laser.Measure(ScannerAt(-60.0 + 2.0 * k, 0, 95.0), 1e-3, rng);
      all.insert(all.end(), points.begin(), points.end());
    }
    return all;
  };
  const auto a = sweep(7);
  const auto b = sweep(7);
  const auto c = sweep(8);
  ASSERT_EQ(a.size(), b.size());
  int differ_from_c = 0;
  int valid = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].Valid(), b[i].Valid()) << i;
    if (!a[i].Valid()) continue;
    ++valid;
    EXPECT_EQ(a[i].x_m, b[i].x_m);
    EXPECT_EQ(a[i].z_m, b[i].z_m);
    EXPECT_EQ(a[i].intensity, b[i].intensity);
    differ_from_c += !c[i].Valid() || c[i].z_m != a[i].z_m;
  }
  EXPECT_GT(valid, 20000);
  EXPECT_GT(differ_from_c, valid / 2) << "another seed, other noise";
}

// On the robot: profiles stream at the configured rate while it moves, stamped on the sensor's
// clock (latency_s off the pose clock), with consecutive counters and no pose.
TEST(SimulatedScanner, SweepStreamsProfilesAtTheRateOnItsOwnClock) {
  CellWorld world(Config(), {});
  SimulatedRobot robot(Config(), world);
  LaserOptions options;
  options.latency_s = 0.0037;
  SimulatedScanner scanner(Config(), world, robot, options);
  robot.Configure();
  robot.Activate();
  scanner.Configure();
  scanner.Activate();
  EXPECT_EQ(scanner.Info().points_per_profile, 1280);
  hw::ScanCommand scan;
  // With the cup pointing down this way, X_FlangeScanner puts the scanner 70 mm to the TCP's
  // base -y and 60 mm above it: the scanner over the boat's centre line, 117 mm above its
  // floor, the cup clear of the walls.
  scan.X_BaseTcp_start = Config().boat.X_BaseBoat * hw::FromKuka({-100, 70, 57, 0, 0, 180});
  scan.length_m = 0.2;
  scan.speed_mps = 0.05;
  scanner.StartAcquisition();
  const hw::CommandResult r = robot.Execute(scan, std::chrono::milliseconds(30000));
  ASSERT_TRUE(r.Ok()) << r.detail;
  scanner.StopAcquisition();
  const std::vector<hw::Profile> profiles = scanner.Read(100000, std::chrono::milliseconds(0));
  const double rate = Config().scanner.profile_rate_hz;
  ASSERT_FALSE(profiles.empty());
  // From the first cycle to the last of the command, one profile every 1 / rate.
  const double span_s =
      hw::ToSeconds(r.done) - hw::ToSeconds(profiles.front().stamp) + options.latency_s;
  EXPECT_NEAR(static_cast<double>(profiles.size()), span_s * rate, 2.0);
  int floor_profiles = 0;
  for (std::size_t k = 0; k < profiles.size(); ++k) {
    const hw::Profile& p = profiles[k];
    EXPECT_EQ(p.points.size(), 1280u);
    // Sensor time minus latency is on the rate's grid of the pose clock.
    const double pose_time = hw::ToSeconds(p.stamp) - options.latency_s;
    EXPECT_NEAR(pose_time * rate, std::round(pose_time * rate), 1e-6) << k;
    if (k > 0) {
      EXPECT_EQ(p.counter, profiles[k - 1].counter + 1);
      EXPECT_NEAR(hw::ToSeconds(p.stamp - profiles[k - 1].stamp), 1.0 / rate, 1e-9);
    }
    // During the sweep the scanner is 117 mm above the floor: the profile is full.
    if (p.stamp - hw::FromSeconds(options.latency_s) >= r.acknowledged &&
        p.stamp - hw::FromSeconds(options.latency_s) <= r.done) {
      ++floor_profiles;
      EXPECT_GT(ValidPoints(p.points).size(), 1200u) << k;
    }
  }
  EXPECT_NEAR(floor_profiles, 0.2 / 0.05 * rate, 0.05 * 0.2 / 0.05 * rate);
  EXPECT_EQ(scanner.Stats().profiles, profiles.size());
  EXPECT_EQ(scanner.Stats().lost_profiles, 0u);
  scanner.Deactivate();
  scanner.Cleanup();
}

// The mean range of the floor over a slow sweep, m.
double MeanFloorRange(const hw::CellConfig& config) {
  CellWorld world(config, {});
  SimulatedRobot robot(config, world);
  SimulatedScanner scanner(config, world, robot, LaserOptions{});
  robot.Configure();
  robot.Activate();
  scanner.Configure();
  scanner.Activate();
  hw::ScanCommand scan;
  scan.X_BaseTcp_start = config.boat.X_BaseBoat * hw::FromKuka({-40, 70, 57, 0, 0, 180});
  scan.length_m = 0.04;
  scan.speed_mps = 0.05;
  scanner.StartAcquisition();
  const hw::CommandResult r = robot.Execute(scan, std::chrono::milliseconds(30000));
  EXPECT_TRUE(r.Ok()) << r.detail;
  scanner.StopAcquisition();
  double sum = 0.0;
  int n = 0;
  for (const hw::Profile& p : scanner.Read(100000, std::chrono::milliseconds(0))) {
    const hw::Timestamp pose_time = p.stamp - hw::FromSeconds(LaserOptions{}.latency_s);
    if (pose_time < r.acknowledged || pose_time > r.done) continue;  // the sweep only
    for (const hw::ProfilePoint& q : ValidPoints(p.points)) {
      sum += q.z_m;
      ++n;
    }
  }
  scanner.Deactivate();
  scanner.Cleanup();
  EXPECT_GT(n, 10000);
  return n > 0 ? sum / n : 0.0;
}

// On an arm as built the scanner measures from where the arm really is, not from the pose the
// robot reports: on a real base 0.8 mm higher than the drawn one the floor is 0.8 mm further.
TEST(SimulatedScanner, OnAnArmAsBuiltTheScannerMeasuresFromWhereTheArmReallyIs) {
  hw::CellConfig raised = Config();
  raised.robot.as_built = hw::RobotAsBuilt{};
  raised.robot.as_built->X_BaseRealBase =
      hw::MakePose(Eigen::Vector3d(0, 0, 0.0008), Eigen::Matrix3d::Identity());
  const double nominal = MeanFloorRange(Config());
  const double as_built = MeanFloorRange(raised);
  EXPECT_NEAR(as_built - nominal, 0.0008, 0.00002);
}

// A new acquisition starts empty; nothing of a stopped one arrives later; a scanner that goes
// away leaves the robot running.
TEST(SimulatedScanner, AcquisitionsDoNotMixAndTheRobotOutlivesTheScanner) {
  CellWorld world(Config(), {});
  SimulatedRobot robot(Config(), world);
  robot.Configure();
  robot.Activate();
  const hw::Pose up = Config().boat.X_BaseBoat * hw::FromKuka({0, 70, 150, 0, 0, 180});
  const hw::Pose down = Config().boat.X_BaseBoat * hw::FromKuka({0, 70, 57, 0, 0, 180});
  {
    SimulatedScanner scanner(Config(), world, robot, LaserOptions{});
    scanner.Configure();
    scanner.Activate();
    scanner.StartAcquisition();
    ASSERT_TRUE(robot.Execute(hw::CameraPoseCommand{up}, std::chrono::milliseconds(30000)).Ok());
    scanner.StopAcquisition();
    const std::size_t first = scanner.Stats().profiles;
    EXPECT_GT(first, 10u);
    // Stopped: the robot moves, nothing is taken.
    ASSERT_TRUE(robot.Execute(hw::CameraPoseCommand{down}, std::chrono::milliseconds(30000)).Ok());
    EXPECT_EQ(scanner.Stats().profiles, first);
    // Restarted: what was left unread of the first acquisition is gone.
    scanner.StartAcquisition();
    EXPECT_TRUE(scanner.Read(100000, std::chrono::milliseconds(0)).empty());
    ASSERT_TRUE(robot.Execute(hw::CameraPoseCommand{up}, std::chrono::milliseconds(30000)).Ok());
    const std::vector<hw::Profile> second = scanner.Read(100000, std::chrono::milliseconds(0));
    ASSERT_FALSE(second.empty());
    EXPECT_GE(second.front().stamp, hw::FromSeconds(world.Time()) - std::chrono::seconds(5));
    scanner.StopAcquisition();
  }
  // The scanner is gone: the robot's cycles no longer call it.
  EXPECT_TRUE(robot.Execute(hw::CameraPoseCommand{down}, std::chrono::milliseconds(30000)).Ok());
}

}  // namespace
}  // namespace binpick::twin

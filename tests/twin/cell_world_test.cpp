#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/twin/cell_world.hpp>

#include "test_config.hpp"

namespace binpick::twin {
namespace {

using test::Config;

// A pellet pose in the boat frame: centre at (x, y, z) mm, axis tilted by tilt_deg about y.
hw::Pose InBoat(double x_mm, double y_mm, double z_mm, double tilt_deg = 0.0) {
  return Config().boat.X_BaseBoat * hw::FromKuka({x_mm, y_mm, z_mm, 0.0, tilt_deg, 0.0});
}

// The physics on its own: no pellet falls asleep (sleeping would hold a toppling one still).
PhysicsOptions Awake() {
  PhysicsOptions physics;
  physics.sleep = false;
  return physics;
}

double TiltDeg(const hw::Pose& X) {
  return hw::RadToDeg(std::acos(std::min(1.0, std::abs(X.linear().col(2).z()))));
}

TEST(CellWorld, StandingPelletStaysStandingOnTheFloor) {
  const double half_length_mm = Config().pellet.length_m / 2 * 1e3;
  CellWorld world(Config(), {InBoat(0, 0, half_length_mm)}, Awake());
  const hw::Pose start = world.PelletPose(0);
  world.Step(10.0);
  const hw::Pose end = world.PelletPose(0);
  EXPECT_LT(TiltDeg(end), 1.0);
  EXPECT_LT((end.translation() - start.translation()).norm(), 0.5e-3);
  EXPECT_LT(world.MaxPenetration(), 0.5e-3);
  EXPECT_EQ(world.Truth()[0].pellet_class, PelletClass::kStanding);
}

TEST(CellWorld, StandingPelletStaysStandingOnAnother) {
  // MuJoCo's single-point convex contact topples this one; multiccd keeps it up.
  const double l_mm = Config().pellet.length_m * 1e3;
  CellWorld world(Config(), {InBoat(0, 0, l_mm / 2), InBoat(0, 0, 1.5 * l_mm)}, Awake());
  world.Step(10.0);
  const hw::Pose top = world.PelletPose(1);
  EXPECT_LT(TiltDeg(top), 1.0);
  const Eigen::Vector3d p_Boat = Config().boat.X_BaseBoat.inverse() * top.translation();
  EXPECT_NEAR(p_Boat.z() * 1e3, 1.5 * l_mm, 0.5);  // still on top, not beside
  EXPECT_NEAR(p_Boat.head<2>().norm() * 1e3, 0.0, 0.5);
  EXPECT_LT(world.MaxPenetration(), 0.5e-3);
}

TEST(CellWorld, TheSameSeedGivesTheSamePile) {
  PileOptions options;
  options.pellets = 30;
  options.layers = 2;
  options.seed = 42;
  const CellWorld a = CellWorld::DropPile(Config(), options);
  const CellWorld b = CellWorld::DropPile(Config(), options);
  ASSERT_EQ(a.PelletCount(), 30);
  for (int i = 0; i < a.PelletCount(); ++i) {
    // To the bit, not just within 1e-9 m.
    EXPECT_EQ(a.PelletPose(i).matrix(), b.PelletPose(i).matrix()) << i;
  }
  EXPECT_EQ(a.Health().warnings, 0);
  options.seed = 43;
  const CellWorld c = CellWorld::DropPile(Config(), options);
  EXPECT_GT((a.PelletPose(0).translation() - c.PelletPose(0).translation()).norm(), 1e-3);
}

// The boat is where the configuration says, turned too: the pile is dropped in its frame and
// its walls hold it there.
TEST(CellWorld, APileStaysInABoatTurnedAndMoved) {
  hw::CellConfig config = Config();
  config.boat.X_BaseBoat =
      config.boat.X_BaseBoat * hw::FromKuka({40.0, -30.0, 0.0, 35.0, 0.0, 0.0});
  PileOptions options;
  options.pellets = 40;
  options.layers = 2;
  options.seed = 3;
  const CellWorld world = CellWorld::DropPile(config, options, Awake());
  EXPECT_TRUE(world.Settled());
  const Eigen::Vector2d half(config.boat.interior_length_m / 2, config.boat.interior_width_m / 2);
  for (const PelletTruth& t : world.Truth()) {
    EXPECT_TRUE(t.inside_boat) << t.id;
    // In the turned boat's own frame, every centre is within the interior.
    const Eigen::Vector3d p_Boat = config.boat.X_BaseBoat.inverse() * t.X_BasePellet.translation();
    EXPECT_LT(std::abs(p_Boat.x()), half.x()) << t.id;
    EXPECT_LT(std::abs(p_Boat.y()), half.y()) << t.id;
    EXPECT_GT(p_Boat.z(), 0.0) << t.id;
  }
}

class HundredPelletPile : public ::testing::TestWithParam<std::uint64_t> {};

// Seed 1 is the demo's; 5 and 8 were the slowest to settle of seeds 1..10.
INSTANTIATE_TEST_SUITE_P(Seeds, HundredPelletPile, ::testing::Values(1u, 5u, 8u));

TEST_P(HundredPelletPile, SettlesInTheBoatWithinThreeSeconds) {
  PileOptions options;
  options.pellets = 100;
  options.layers = 3;
  options.seed = GetParam();
  // Awake: "settled" is then the physics' own, not sleep holding pellets still.
  CellWorld world = CellWorld::DropPile(Config(), options, Awake());
  // Settled: every pellet slower than 1 mm/s for 0.3 s (the 0.3 s included), within 3 s.
  EXPECT_TRUE(world.Settled());
  EXPECT_LT(world.SettleTime(), 3.0);
  std::printf("100-pellet pile, seed %d: settled after %.2f s simulated\n",
              static_cast<int>(options.seed), world.SettleTime());
  const SimulationHealth health = world.Health();
  EXPECT_EQ(health.warnings, 0);
  EXPECT_LT(health.max_contacts, health.contact_capacity);
  EXPECT_LT(world.MaxPelletSpeed(), options.settle_speed_mps);
  EXPECT_LT(world.SettlePenetration(), 0.5e-3);
  const std::vector<PelletTruth> truth = world.Truth();
  ASSERT_EQ(truth.size(), 100u);
  int counts[3] = {0, 0, 0};
  int half_visible = 0;
  for (const PelletTruth& t : truth) {
    EXPECT_TRUE(t.inside_boat) << "pellet " << t.id << " left the boat";
    EXPECT_GE(t.visible_fraction, 0.0);
    EXPECT_LE(t.visible_fraction, 1.0);
    ++counts[static_cast<int>(t.pellet_class)];
    half_visible += t.visible_fraction >= 0.5;
  }
  // A realistic pile: all three classes, some pellets buried.
  EXPECT_GT(counts[static_cast<int>(PelletClass::kStanding)], 0);
  EXPECT_GT(counts[static_cast<int>(PelletClass::kLying)], 0);
  EXPECT_GT(counts[static_cast<int>(PelletClass::kSlanted)], 0);
  // Mostly one layer in a boat this size, but some pellets lie on others.
  EXPECT_GT(half_visible, 60);
  EXPECT_LT(half_visible, 100);
  // Settled means settled: in another second no pellet moves by 1 mm.
  std::vector<hw::Pose> before;
  for (int i = 0; i < world.PelletCount(); ++i) before.push_back(world.PelletPose(i));
  world.Step(1.0);
  for (int i = 0; i < world.PelletCount(); ++i) {
    EXPECT_LT(
        (world.PelletPose(i).translation() - before[static_cast<std::size_t>(i)].translation())
            .norm(),
        1e-3)
        << i;
  }
  for (const PelletTruth& t : world.Truth()) EXPECT_TRUE(t.inside_boat) << t.id;
  EXPECT_EQ(world.Health().warnings, 0);
}

TEST(CellWorld, VisibleFractionFromAbove) {
  // Two lying pellets crossed: the lower one is partly covered, the upper one not at all; a
  // third lies alone.
  const double d_mm = Config().pellet.diameter_m * 1e3;
  const hw::Pose lower = InBoat(0, 0, d_mm / 2, 90.0);  // axis along boat x
  const hw::Pose upper =
      Config().boat.X_BaseBoat * hw::FromKuka({0, 0, 1.5 * d_mm, 90.0, 90.0, 0.0});  // along y
  const hw::Pose alone = InBoat(80, 40, d_mm / 2, 90.0);
  const CellWorld world(Config(), {lower, upper, alone});
  const std::vector<PelletTruth> truth = world.Truth();
  EXPECT_NEAR(truth[1].visible_fraction, 1.0, 1e-9);
  EXPECT_NEAR(truth[2].visible_fraction, 1.0, 1e-9);
  // The upper pellet (12 mm wide) covers the middle 12 of the lower one's 14 mm: 2/14 = 0.143
  // is exposed; the 16 samples along the side resolve it as 2/16.
  EXPECT_NEAR(truth[0].visible_fraction, 2.0 / 16.0, 1e-9);
  EXPECT_EQ(truth[0].pellet_class, PelletClass::kLying);
}

TEST(CellWorld, VisibleFractionOfACoveredEnd) {
  // A standing pellet with a lying one across its top end: the end is the part seen from above;
  // the lying pellet (12 mm wide) covers a 12 mm band through the middle of the 12 mm disc, all
  // but nothing of it. Moved 9 mm aside, it covers a sliver.
  const double d_mm = Config().pellet.diameter_m * 1e3;
  const double l_mm = Config().pellet.length_m * 1e3;
  const hw::Pose standing = InBoat(0, 0, l_mm / 2);
  const CellWorld covered(Config(), {standing, InBoat(0, 0, l_mm + d_mm / 2, 90.0)});
  EXPECT_LT(covered.Truth()[0].visible_fraction, 0.05);
  const CellWorld sliver(Config(), {standing, InBoat(0, 9, l_mm + d_mm / 2, 90.0)});
  const double seen = sliver.Truth()[0].visible_fraction;
  EXPECT_GT(seen, 0.5);
  EXPECT_LT(seen, 0.95);
}

TEST(CellWorld, Classification) {
  EXPECT_EQ(hw::PostureOfAxis({0, 0, 1}), PelletClass::kStanding);
  EXPECT_EQ(hw::PostureOfAxis({0, 0, -1}), PelletClass::kStanding);  // either way up
  EXPECT_EQ(hw::PostureOfAxis({1, 0, 0}), PelletClass::kLying);
  EXPECT_EQ(hw::PostureOfAxis({1, 0, 1}), PelletClass::kSlanted);
  const double just_standing = std::tan(hw::DegToRad(14.0));
  EXPECT_EQ(hw::PostureOfAxis({just_standing, 0, 1}), PelletClass::kStanding);
  EXPECT_EQ(hw::PostureOfAxis({std::tan(hw::DegToRad(16.0)), 0, 1}), PelletClass::kSlanted);
}

TEST(CellWorld, PileOptionsOutOfRange) {
  PileOptions options;
  options.layers = 4;
  EXPECT_THROW(CellWorld::DropPile(Config(), options), Error);
  options.layers = 1;
  options.pellets = 0;
  EXPECT_THROW(CellWorld::DropPile(Config(), options), Error);
}

// A world that cannot be simulated (here a camera mounted 1e30 mm from the flange, which the
// loader refuses but a configuration made in code need not) is refused at its first step, with
// the likely keys, instead of settling for ever at 0 s.
TEST(CellWorld, AWorldWhoseTimeStopsOrWhoseStateIsNotFiniteIsRefused) {
  for (const double far_m : {1e27, 1e12}) {
    hw::CellConfig cfg = Config();
    cfg.calibration.X_FlangeCamera.translation() = Eigen::Vector3d(far_m, 0, 0);
    PileOptions options;
    options.pellets = 5;
    try {
      CellWorld world = CellWorld::DropPile(cfg, options);
      world.Step(0.1);
      // A world that does step must have stepped.
      EXPECT_GT(world.Time(), 0.0) << far_m;
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_TRUE(what.find("time stopped advancing") != std::string::npos ||
                  what.find("state is not finite") != std::string::npos ||
                  what.find("X_FlangeCamera") != std::string::npos)
          << what;
      EXPECT_NE(what.find("calibration.X_FlangeTcp, X_FlangeCamera, X_FlangeScanner"),
                std::string::npos)
          << what;
    }
  }
}

}  // namespace
}  // namespace binpick::twin

// The simulated robot, suction and tube in the cell world: known targets, known answers.
#include <cmath>
#include <ostream>
#include <random>

#include <gtest/gtest.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_robot.hpp>

#include "test_config.hpp"

namespace binpick::twin {
namespace {

using std::chrono::milliseconds;

using test::Config;

// Boat frame, mm and deg (KUKA X Y Z A B C).
hw::Pose InBoat(double x, double y, double z, double a = 0, double b = 0, double c = 0) {
  return Config().boat.X_BaseBoat * hw::FromKuka({x, y, z, a, b, c});
}

// The TCP pointing straight down (the cup's z along base -z) at a point of the boat frame, mm.
hw::Pose CupDownAt(double x, double y, double z) { return InBoat(x, y, z, 0, 0, 180); }

constexpr milliseconds kTimeout{20000};

struct Cell {
  explicit Cell(std::vector<hw::Pose> pellets, PhysicsOptions physics = {})
      : world(Config(), pellets, physics), robot(Config(), world) {
    robot.Configure();
    robot.Activate();
  }
  CellWorld world;
  SimulatedRobot robot;
};

// The generated cell's arm is the kinematics library's arm, tool included.
TEST(CellArm, MjcfChainMatchesTheKinematicsWithTheTool) {
  CellWorld world(Config(), {});
  const hw::Kr5Kinematics kr5(Config().calibration.X_FlangeTcp);
  std::mt19937_64 rng(11);
  const hw::JointLimits& limits = kr5.Limits();
  double worst_m = 0.0;
  for (int trial = 0; trial < 100; ++trial) {
    hw::Joints q;
    for (int i = 0; i < hw::kNumJoints; ++i)
      q[i] = std::uniform_real_distribution<double>(limits.min[i], limits.max[i])(rng);
    world.SetArmJoints(q);
    const hw::Pose tcp = world.TcpPose();
    const hw::Pose expected = kr5.Forward(q);
    worst_m = std::max(worst_m, (tcp.translation() - expected.translation()).norm());
    ASSERT_LT((tcp.translation() - expected.translation()).norm(), 0.1e-3) << trial;
    ASSERT_LT(hw::RotationAngleBetween(tcp.linear(), expected.linear()), 1e-6) << trial;
    ASSERT_LT((world.FlangePose().translation() - kr5.ForwardFlange(q).translation()).norm(),
              0.1e-3);
  }
  std::printf("worst TCP difference over 100 configurations: %.3g mm\n", worst_m * 1e3);
}

TEST(SimulatedRobot, PtpIsSynchronisedAndWithinTheAxisLimits) {
  Cell cell({});
  std::vector<hw::RobotState> states;
  cell.robot.AddCycleObserver([&](const hw::RobotState& s) { states.push_back(s); });
  const hw::Joints start = Config().robot.home;
  // Far enough round A1 that the leading axis reaches its speed limit.
  const hw::Pose target = hw::FromKuka({400, -600, 300, 0, 0, 180});
  const hw::CommandResult r = cell.robot.Execute(hw::CameraPoseCommand{target}, kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;
  EXPECT_LT((r.state.X_BaseTcp.translation() - target.translation()).norm(), 1e-6);
  EXPECT_LT(hw::RotationAngleBetween(r.state.X_BaseTcp.linear(), target.linear()), 1e-6);
  const AxisLimits limits =
      ScaledAxisLimits(hw::JointLimits::Kr5Arc(), Config().robot.speeds.ptp_fraction,
                       Config().robot.speeds.acceleration_fraction);
  const double dt = 0.012;
  const hw::Joints end = states.back().joints;
  const hw::Joints travel = end - start;
  hw::Joints previous_v = hw::Joints::Zero();
  double peak_fraction = 0.0;  // of the slowest axis's speed limit
  for (std::size_t k = 1; k < states.size(); ++k) {
    const hw::Joints v = (states[k].joints - states[k - 1].joints) / dt;
    for (int i = 0; i < hw::kNumJoints; ++i) {
      ASSERT_LE(std::abs(v[i]), limits.velocity[i] * 1.0001) << "A" << i + 1 << " cycle " << k;
      ASSERT_LE(std::abs(v[i] - previous_v[i]) / dt, limits.acceleration[i] * 1.01)
          << "A" << i + 1 << " cycle " << k;
      peak_fraction = std::max(peak_fraction, std::abs(v[i]) / limits.velocity[i]);
    }
    previous_v = v;
    // Synchronised: every moving axis has done the same fraction of its travel.
    const hw::Joints done = states[k].joints - start;
    int lead = 0;
    for (int i = 0; i < hw::kNumJoints; ++i)
      if (std::abs(travel[i]) > std::abs(travel[lead])) lead = i;
    const double fraction = done[lead] / travel[lead];
    for (int i = 0; i < hw::kNumJoints; ++i) {
      if (std::abs(travel[i]) > 1e-3) {
        ASSERT_NEAR(done[i] / travel[i], fraction, 1e-9);
      }
    }
  }
  // The leading axis reaches its (overridden) speed limit: the move is as fast as allowed.
  EXPECT_GT(peak_fraction, 0.99);
  // Stamped every 12 ms on the simulated clock (a status change may repeat a stamp), and the
  // pose stream has them all.
  for (std::size_t k = 1; k < states.size(); ++k) {
    const auto step = (states[k].stamp - states[k - 1].stamp).count();
    ASSERT_TRUE(step == 12'000'000 || (step == 0 && states[k].status != states[k - 1].status))
        << step;
  }
  const hw::PoseHistory poses = cell.robot.PosesBetween(r.acknowledged, r.done);
  EXPECT_GE(poses.Size(), states.size() - 1);
  EXPECT_TRUE(cell.robot.Collisions().empty());
}

TEST(SimulatedRobot, ScanSweepIsAStraightLineAtTheScanSpeed) {
  Cell cell({});
  hw::ScanCommand scan;
  scan.X_BaseTcp_start = CupDownAt(-150, 0, 250);
  scan.length_m = 0.30;
  scan.speed_mps = 0.05;
  const hw::CommandResult r = cell.robot.Execute(scan, kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;
  const hw::PoseHistory sweep = cell.robot.PosesBetween(r.acknowledged, r.done);
  ASSERT_GT(sweep.Size(), 100u);
  const Eigen::Vector3d a = scan.X_BaseTcp_start.translation();
  double worst_off_line = 0.0;
  int cruising = 0;
  for (std::size_t k = 0; k < sweep.Size(); ++k) {
    const Eigen::Vector3d p = sweep.Sample(k).pose.translation();
    worst_off_line = std::max(worst_off_line, std::hypot(p.y() - a.y(), p.z() - a.z()));
    EXPECT_LT(
        hw::RotationAngleBetween(sweep.Sample(k).pose.linear(), scan.X_BaseTcp_start.linear()),
        1e-4);
    if (k > 0) {
      const double v = (p - sweep.Sample(k - 1).pose.translation()).norm() /
                       hw::ToSeconds(sweep.Sample(k).stamp - sweep.Sample(k - 1).stamp);
      ASSERT_LE(v, scan.speed_mps * 1.001);
      cruising += v > scan.speed_mps * 0.999;
    }
  }
  EXPECT_LT(worst_off_line, 0.05e-3);  // within 0.05 mm of the line
  EXPECT_GT(cruising, 400);            // 0.3 m at 0.05 m/s: 6 s, 500 cycles, mostly at speed
  EXPECT_NEAR(sweep.Sample(sweep.Size() - 1).pose.translation().x() - a.x(), 0.30, 1e-6);
}

TEST(SimulatedRobot, RefusesWhatItCannotDoWithoutMoving) {
  Cell cell({});
  const hw::Joints before = cell.world.ArmJoints();
  struct Case {
    hw::RobotCommand command;
    const char* expect;
  };
  hw::Pose nan_pose = CupDownAt(0, 0, 200);
  nan_pose.translation().x() = std::nan("");
  const std::vector<Case> cases = {
      {hw::CameraPoseCommand{hw::FromKuka({750, 0, 30, 0, 0, 180})}, "outside the safety envelope"},
      {hw::CameraPoseCommand{hw::FromKuka({1290, 0, 1390, 0, 0, 180})}, "unreachable"},
      {hw::CameraPoseCommand{nan_pose}, "the camera pose is not finite"},
      {hw::ScanCommand{CupDownAt(-150, 0, 250), 0.0, 0.05}, "non-zero length"},
      {hw::ScanCommand{CupDownAt(-150, 0, 250), 0.9, 0.05}, "safety envelope"},
      {hw::CalibrateCommand{}, "no calibration poses"},
  };
  for (const Case& c : cases) {
    const hw::CommandResult r = cell.robot.Execute(c.command, kTimeout);
    EXPECT_EQ(r.status, hw::CommandStatus::kRefused) << r.detail;
    EXPECT_NE(r.detail.find(c.expect), std::string::npos) << r.detail;
    EXPECT_EQ(cell.world.ArmJoints(), before);
  }
}

TEST(SimulatedRobot, HittingTheBoatWallStopsTheArmWithAFault) {
  Cell cell({});
  // Straight down onto the +x wall's top edge.
  const double wall_x = Config().boat.interior_length_m / 2 * 1e3 + 1.5;
  const hw::CommandResult r =
      cell.robot.Execute(hw::CameraPoseCommand{CupDownAt(wall_x, 0, 30)}, kTimeout);
  EXPECT_EQ(r.status, hw::CommandStatus::kFault);
  EXPECT_NE(r.detail.find("touched boat_"), std::string::npos) << r.detail;
  ASSERT_FALSE(cell.robot.Collisions().empty());
  EXPECT_LT(cell.robot.Collisions().front().penetration_m, 2e-3);
  // It holds on the fault.
  EXPECT_EQ(cell.robot.Execute(hw::HomeCommand{}, kTimeout).status, hw::CommandStatus::kFault);
}

TEST(SimulatedRobot, StopAndTimeoutBrakeToAHalt) {
  {
    Cell cell({});
    cell.robot.AddCycleObserver([&](const hw::RobotState& s) {
      if (hw::ToSeconds(s.stamp) > 0.3) cell.robot.Stop();
    });
    const hw::CommandResult r =
        cell.robot.Execute(hw::CameraPoseCommand{CupDownAt(0, 0, 200)}, kTimeout);
    EXPECT_EQ(r.status, hw::CommandStatus::kStopped) << r.detail;
    const hw::PoseHistory tail =
        cell.robot.PosesBetween(r.state.stamp - milliseconds(24), r.state.stamp);
    ASSERT_GE(tail.Size(), 2u);
    EXPECT_LT((tail.Sample(tail.Size() - 1).pose.translation() -
               tail.Sample(tail.Size() - 2).pose.translation())
                  .norm(),
              1e-3);  // at rest: under 1 mm per cycle in its last cycle
  }
  {
    Cell cell({});
    const hw::CommandResult r =
        cell.robot.Execute(hw::CameraPoseCommand{CupDownAt(0, 0, 200)}, milliseconds(200));
    EXPECT_EQ(r.status, hw::CommandStatus::kTimeout) << r.detail;
  }
}

// A standing pellet in an empty boat, picked by its top face.
TEST(Suction, SealsSquareOnAndLiftsThePellet) {
  const double h = Config().pellet.length_m / 2 * 1e3;
  Cell cell({InBoat(20, 10, h)});
  const hw::CommandResult r =
      cell.robot.Execute(hw::PickCommand{CupDownAt(20, 10, 2 * h), 0.05}, kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;
  EXPECT_TRUE(r.state.vacuum);
  EXPECT_EQ(cell.world.HeldPellet(), 0);
  EXPECT_EQ(cell.world.Location(0), PelletLocation::kHeld);
  // Lifted with the cup: 50 mm up, hanging under it.
  const Eigen::Vector3d p = cell.world.PelletPose(0).translation();
  const Eigen::Vector3d tip = cell.world.TcpPose().translation();
  EXPECT_NEAR(tip.z() - p.z(), h * 1e-3, 0.5e-3);
  EXPECT_NEAR(p.z(), InBoat(20, 10, h + 50).translation().z(), 1e-3);
}

TEST(Suction, SealsSquareOnTheCurvedSide) {
  const double r_mm = Config().pellet.diameter_m / 2 * 1e3;
  Cell cell({InBoat(0, 0, r_mm, 0, 90, 0)});  // lying along boat x
  const hw::CommandResult r =
      cell.robot.Execute(hw::PickCommand{CupDownAt(0, 0, 2 * r_mm), 0.05}, kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;
  EXPECT_TRUE(r.state.vacuum);
}

TEST(Suction, RefusesToSealThirtyDegreesOff) {
  const double h = Config().pellet.length_m / 2 * 1e3;
  Cell cell({InBoat(0, 0, h)});
  // The cup tilted 30 deg about the boat's x axis, its tip on the top face's centre. (Tilted
  // the other way, the scanner housing beside the cup would swing down into the boat's wall.)
  const hw::Pose tilted = InBoat(0, 0, 2 * h, 0, 0, 150);
  const hw::CommandResult r = cell.robot.Execute(hw::PickCommand{tilted, 0.05}, kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;  // the pick ran; the vacuum switch says it failed
  EXPECT_FALSE(r.state.vacuum);
  EXPECT_EQ(cell.world.HeldPellet(), -1);
  EXPECT_EQ(cell.world.Location(0), PelletLocation::kBoat);
}

TEST(Suction, AWeakVacuumCannotHoldThePellet) {
  const double h = Config().pellet.length_m / 2 * 1e3;
  PhysicsOptions physics;
  physics.suction.vacuum_pa = 500;  // 0.025 N on an 8 mm cup: less than the pellet's weight
  Cell cell({InBoat(0, 0, h)}, physics);
  cell.world.TakeSuctionEvents();
  const hw::CommandResult r =
      cell.robot.Execute(hw::PickCommand{CupDownAt(0, 0, 2 * h), 0.05}, kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;
  EXPECT_FALSE(r.state.vacuum);
  EXPECT_EQ(cell.world.Location(0), PelletLocation::kBoat);
}

// Released from the cup above the tube.
struct TubeDrop {
  double offset_mm;
  double tilt_deg;
  PelletLocation expected;
};
void PrintTo(const TubeDrop& d, std::ostream* os) {
  *os << d.offset_mm << " mm off the axis, tilted " << d.tilt_deg << " deg";
}

class TubeRelease : public ::testing::TestWithParam<TubeDrop> {};

TEST_P(TubeRelease, EndsWhereTheGeometrySays) {
  const TubeDrop drop = GetParam();
  const hw::Pose X_BaseTube = Config().tube.X_BaseTube;
  const double h_mm = Config().pellet.length_m / 2 * 1e3;
  // Axis along the tube (tilted about its x), the pellet's lower end 15 mm above the mouth.
  const hw::Pose X_BasePellet =
      X_BaseTube * hw::FromKuka({drop.offset_mm, 0, h_mm + 15, 0, 0, drop.tilt_deg});
  CellWorld world(Config(), {X_BasePellet});
  world.Step(1.5);
  EXPECT_EQ(world.Location(0), drop.expected)
      << "ended in " << ToString(world.Location(0)) << " at "
      << hw::FormatKuka(hw::ToKuka(X_BaseTube.inverse() * world.PelletPose(0)));
}

INSTANTIATE_TEST_SUITE_P(
    Tube, TubeRelease,
    ::testing::Values(TubeDrop{0, 0, PelletLocation::kCollector},  // coaxial: falls through
                      TubeDrop{0.3, 1, PelletLocation::kCollector},
                      TubeDrop{10, 0, PelletLocation::kLost},    // on the rim: off it
                      TubeDrop{4, 0, PelletLocation::kMouth},    // lands on the rim
                      TubeDrop{0, 40, PelletLocation::kMouth}),  // tilted: jams in the mouth
    [](const ::testing::TestParamInfo<TubeDrop>& drop) {
      return "offset" + std::to_string(static_cast<int>(drop.param.offset_mm * 10)) +
             "tenthmm_tilt" + std::to_string(static_cast<int>(drop.param.tilt_deg)) + "deg";
    });

TEST(SimulatedRobot, PicksAndDropsAPelletIntoTheCollector) {
  const double h = Config().pellet.length_m / 2 * 1e3;
  Cell cell({InBoat(-30, 20, h)});
  ASSERT_TRUE(cell.robot.Execute(hw::PickCommand{CupDownAt(-30, 20, 2 * h), 0.05}, kTimeout).Ok());
  ASSERT_TRUE(cell.world.Vacuum());
  // The pellet hangs under the cup, coaxial: its lower end 15 mm above the mouth.
  const hw::Pose drop = Config().tube.X_BaseTube * hw::FromKuka({0, 0, 2 * h + 15, 0, 0, 180});
  const hw::CommandResult r = cell.robot.Execute(hw::DropCommand{drop}, kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;
  EXPECT_FALSE(r.state.vacuum);
  cell.world.Step(1.0);
  EXPECT_EQ(cell.world.Location(0), PelletLocation::kCollector) << ToString(cell.world.Location(0));
  EXPECT_TRUE(cell.robot.Collisions().empty()) << cell.robot.Collisions().front().other_geom;
}

// Sleeping: the tool wakes the pellets it comes near, and only those.
TEST(Sleeping, TheToolWakesWhatItComesNear) {
  PileOptions options;
  options.pellets = 30;
  options.seed = 3;
  CellWorld world = CellWorld::DropPile(Config(), options);
  ASSERT_TRUE(world.Settled());
  EXPECT_EQ(world.AsleepCount(), 30);
  std::vector<hw::Pose> before;
  for (int i = 0; i < world.PelletCount(); ++i) before.push_back(world.PelletPose(i));
  SimulatedRobot robot(Config(), world);
  int fewest_asleep = world.AsleepCount();
  robot.AddCycleObserver(
      [&](const hw::RobotState&) { fewest_asleep = std::min(fewest_asleep, world.AsleepCount()); });
  robot.Configure();
  robot.Activate();
  // Over the middle of the boat, 60 mm above the floor: nothing near.
  ASSERT_TRUE(robot.Execute(hw::CameraPoseCommand{CupDownAt(0, 0, 90)}, kTimeout).Ok());
  EXPECT_EQ(fewest_asleep, 30);
  // Pick the highest pellet from straight above: the tool wakes it and its neighbours.
  int top = 0;
  for (int i = 0; i < world.PelletCount(); ++i)
    if (world.PelletPose(i).translation().z() > world.PelletPose(top).translation().z()) top = i;
  const Eigen::Vector3d c = world.PelletPose(top).translation();
  const hw::CommandResult r =
      robot.Execute(hw::PickCommand{hw::MakePose(c + Eigen::Vector3d(0, 0, 0.02),
                                                 hw::FromKuka({0, 0, 0, 0, 0, 180}).linear()),
                                    0.05},
                    kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;
  EXPECT_LT(fewest_asleep, 30);
  EXPECT_GT(fewest_asleep, 0);
  // What the tool did not come near did not move.
  for (int i = 0; i < world.PelletCount(); ++i) {
    if ((before[static_cast<std::size_t>(i)].translation() - c).norm() < 0.05) continue;
    EXPECT_LT(
        (world.PelletPose(i).translation() - before[static_cast<std::size_t>(i)].translation())
            .norm(),
        1e-6)
        << i;
  }
}

// The cup seals on a pellet of a sleeping pile (the world simulates nothing until the tool
// comes near) and lifts it.
TEST(Sleeping, APelletOfASleepingPileIsPickedLikeAnyOther) {
  PileOptions options;
  options.pellets = 30;
  options.seed = 5;
  CellWorld world = CellWorld::DropPile(Config(), options);
  ASSERT_EQ(world.AsleepCount(), 30);
  // The upright pellet nearest the boat's centre, its top face up.
  const Eigen::Vector3d centre = Config().boat.X_BaseBoat.translation();
  int pick = -1;
  for (int i = 0; i < world.PelletCount(); ++i) {
    const hw::Pose X = world.PelletPose(i);
    if (std::abs(X.linear().col(2).z()) < 0.995) continue;
    if (pick < 0 ||
        (X.translation() - centre).norm() < (world.PelletPose(pick).translation() - centre).norm())
      pick = i;
  }
  ASSERT_GE(pick, 0) << "no upright pellet in this pile";
  const hw::Pose X_BasePellet = world.PelletPose(pick);
  const Eigen::Vector3d axis_up =
      X_BasePellet.linear().col(2) * (X_BasePellet.linear().col(2).z() > 0 ? 1.0 : -1.0);
  const Eigen::Vector3d top = X_BasePellet.translation() + axis_up * (Config().pellet.length_m / 2);
  SimulatedRobot robot(Config(), world);
  robot.Configure();
  robot.Activate();
  const hw::CommandResult r = robot.Execute(
      hw::PickCommand{hw::MakePose(top, hw::FromKuka({0, 0, 0, 0, 0, 180}).linear()), 0.05},
      kTimeout);
  ASSERT_TRUE(r.Ok()) << r.detail;
  EXPECT_TRUE(r.state.vacuum);
  EXPECT_EQ(world.HeldPellet(), pick);
  EXPECT_EQ(world.Location(pick), PelletLocation::kHeld);
  EXPECT_GT(world.PelletPose(pick).translation().z(), X_BasePellet.translation().z() + 0.04);
}

}  // namespace
}  // namespace binpick::twin

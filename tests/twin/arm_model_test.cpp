#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/twin/arm_model.hpp>

namespace binpick::twin {
namespace {

// The MuJoCo model and binpick's analytic model are the same arm: the twin's flange is where the
// kinematics say it is, so IK targets computed by the controller land in the simulation.
TEST(ArmModel, MatchesTheAnalyticKinematics) {
  ArmModel arm(ArmModel::DefaultModelPath());
  const hw::Kr5Kinematics kr5;
  const hw::JointLimits limits = arm.Limits();
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 2000; ++trial) {
    hw::Joints q;
    for (int i = 0; i < hw::kNumJoints; ++i) {
      q[i] = std::uniform_real_distribution<double>(limits.min[i], limits.max[i])(rng);
    }
    const hw::Pose mujoco = arm.FlangePose(q);
    const hw::Pose analytic = kr5.ForwardFlange(q);
    ASSERT_LT((mujoco.translation() - analytic.translation()).norm(), 1e-9) << trial;
    ASSERT_LT(hw::RotationAngleBetween(mujoco.linear(), analytic.linear()), 1e-9) << trial;
  }
  EXPECT_EQ(arm.WarningCount(), 0);
}

TEST(ArmModel, JointRangesAreTheDatasheetLimits) {
  const ArmModel arm(ArmModel::DefaultModelPath());
  const hw::JointLimits model = arm.Limits();
  const hw::JointLimits datasheet = hw::JointLimits::Kr5Arc();
  for (int i = 0; i < hw::kNumJoints; ++i) {
    EXPECT_NEAR(model.min[i], datasheet.min[i], 1e-12) << "A" << i + 1;
    EXPECT_NEAR(model.max[i], datasheet.max[i], 1e-12) << "A" << i + 1;
  }
}

TEST(ArmModel, BadFilesAreClearErrors) {
  try {
    ArmModel arm("/nonexistent/arm.xml");
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot load arm model '/nonexistent/arm.xml'"),
              std::string::npos)
        << e.what();
  }
  const auto path = std::filesystem::temp_directory_path() / "binpick_arm_without_flange.xml";
  {
    std::ofstream f(path);
    f << R"(<mujoco><worldbody><body name="kr5_base"><geom size="0.1"/></body></worldbody></mujoco>)";
  }
  try {
    ArmModel arm(path);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("has no site named 'flange'"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
}

// Random joint values inside the model's ranges.
std::vector<hw::Joints> RandomJoints(const ArmModel& arm, int n, std::uint64_t seed) {
  const hw::JointLimits limits = arm.Limits();
  std::mt19937_64 rng(seed);
  std::vector<hw::Joints> out;
  for (int k = 0; k < n; ++k) {
    hw::Joints q;
    for (int i = 0; i < hw::kNumJoints; ++i)
      q[i] = std::uniform_real_distribution<double>(limits.min[i], limits.max[i])(rng);
    out.push_back(q);
  }
  return out;
}

void ExpectSamePose(const hw::Pose& a, const hw::Pose& b, const std::string& what) {
  EXPECT_LT((a.translation() - b.translation()).norm(), 1e-9) << what;
  EXPECT_LT(hw::RotationAngleBetween(a.linear(), b.linear()), 1e-9) << what;
}

// Each of a real arm's errors, alone, moves the flange by what it must: a base offset the whole
// arm, a joint's zero offset as that joint turned further, an origin error of A1 (whose parent is
// the base) the flange by the same vector.
TEST(ArmModel, AsBuiltErrorsMoveTheFlangeByWhatTheyAre) {
  const ArmModel nominal(ArmModel::DefaultModelPath());
  const hw::Kr5Kinematics kr5;
  const std::vector<hw::Joints> qs = RandomJoints(nominal, 200, 11);

  hw::RobotAsBuilt base;
  base.X_BaseRealBase = hw::FromKuka({0.6, -0.4, 0.3, 0.03, -0.02, 0.015});  // mm, deg
  ArmModel arm_base(ArmModel::DefaultModelPath(), base);
  for (const hw::Joints& q : qs)
    ExpectSamePose(arm_base.FlangePose(q), base.X_BaseRealBase * kr5.ForwardFlange(q), "base");

  for (int j = 0; j < hw::kNumJoints; ++j) {
    hw::RobotAsBuilt offset;
    offset.joint_offsets_rad[j] = hw::DegToRad(0.05);
    ArmModel arm(ArmModel::DefaultModelPath(), offset);
    for (const hw::Joints& q : qs) {
      hw::Joints turned = q;
      turned[j] += hw::DegToRad(0.05);
      ExpectSamePose(arm.FlangePose(q), kr5.ForwardFlange(turned), "A" + std::to_string(j + 1));
    }
  }

  hw::RobotAsBuilt origin;
  origin.joint_origin_errors_m[0] = Eigen::Vector3d(0.2e-3, -0.1e-3, 0.3e-3);
  ArmModel arm_origin(ArmModel::DefaultModelPath(), origin);
  for (const hw::Joints& q : qs) {
    hw::Pose expected = kr5.ForwardFlange(q);
    expected.translation() += origin.joint_origin_errors_m[0];
    ExpectSamePose(arm_origin.FlangePose(q), expected, "A1's origin");
  }
  EXPECT_EQ(arm_origin.WarningCount(), 0);
}

// The cell as built: an uncalibrated KR 5's absolute error, of the order of a millimetre at the
// flange over the workspace (REFERENCE.md's arm, the errors of scenes/cell-as-built.yaml).
TEST(ArmModel, TheCellAsBuiltIsAnUncalibratedArm) {
  const hw::CellConfig cfg = hw::LoadCellConfig(BINPICK_SCENES_DIR "/cell-as-built.yaml");
  ASSERT_TRUE(cfg.robot.as_built.has_value());
  ArmModel arm(ArmModel::DefaultModelPath(), *cfg.robot.as_built);
  const hw::Kr5Kinematics kr5;
  double largest = 0.0;
  double smallest = 1.0;
  for (const hw::Joints& q : RandomJoints(arm, 500, 3)) {
    const double e = (arm.FlangePose(q).translation() - kr5.ForwardFlange(q).translation()).norm();
    largest = std::max(largest, e);
    smallest = std::min(smallest, e);
  }
  EXPECT_GT(smallest, 0.1e-3);
  EXPECT_GT(largest, 0.5e-3);
  EXPECT_LT(largest, 5e-3);
}

TEST(ArmModel, AsBuiltNeedsJointsAboutTheirBodysZ) {
  const auto path = std::filesystem::temp_directory_path() / "binpick_arm_tilted_joint.xml";
  {
    std::ofstream f(path);
    f << R"(<mujoco><worldbody><body name="kr5_base"><body name="l1" euler="0 0 0">)"
      << R"(<joint name="A1" type="hinge" axis="1 0 0"/><geom size="0.1"/></body></body>)"
      << R"(</worldbody></mujoco>)";
  }
  try {
    ArmModel arm(path, hw::RobotAsBuilt{});
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("joint A1 turns about '1 0 0'"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace binpick::twin

#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace binpick::twin

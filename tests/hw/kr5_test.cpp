#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/kr5.hpp>

namespace binpick::hw {
namespace {

constexpr double kCheckToleranceMm = 0.01;   // REFERENCE.md check values
constexpr double kRoundTripPosition = 1e-6;  // m
constexpr double kRoundTripAngle = 1e-6;     // rad

struct CheckValue {
  std::array<double, 6> axes_deg;
  Eigen::Vector3d flange_mm;
  Eigen::Vector3d flange_z;  // where the flange points
};

TEST(Kr5Forward, ReproducesTheReferenceCheckValues) {
  const std::vector<CheckValue> checks = {
      {{0, -90, 90, 0, 90, 0}, {800.0, 0.0, 1005.0}, -Eigen::Vector3d::UnitZ()},
      {{0, -90, 90, 0, -90, 0}, {800.0, 0.0, 1235.0}, Eigen::Vector3d::UnitZ()},
      {{30, -90, 90, 0, 90, 0}, {692.8, -400.0, 1005.0}, -Eigen::Vector3d::UnitZ()},
      {{0, -90, 90, 0, 0, 0}, {915.0, 0.0, 1120.0}, Eigen::Vector3d::UnitX()},
  };
  const Kr5Kinematics kr5;
  for (const auto& check : checks) {
    const Pose X = kr5.ForwardFlange(JointsFromDegrees(check.axes_deg));
    // 692.8 is rounded to 0.1 mm in the table; the exact value is 800 cos 30.
    const double tolerance = check.axes_deg[0] == 30 ? 0.05 : kCheckToleranceMm;
    EXPECT_NEAR(X.translation().x() * 1e3, check.flange_mm.x(), tolerance);
    EXPECT_NEAR(X.translation().y() * 1e3, check.flange_mm.y(), tolerance);
    EXPECT_NEAR(X.translation().z() * 1e3, check.flange_mm.z(), tolerance);
    EXPECT_TRUE(X.linear().col(2).isApprox(check.flange_z, 1e-12));
  }
  const Pose X = kr5.ForwardFlange(JointsFromDegrees({30, -90, 90, 0, 90, 0}));
  EXPECT_NEAR(X.translation().x(), 0.8 * std::cos(DegToRad(30)), 1e-11);
  EXPECT_NEAR(X.translation().y(), -0.4, 1e-11);  // positive A1 turns towards -Y
}

TEST(Kr5Forward, ToolCentrePoint) {
  const Pose X_FlangeTcp = FromKuka({0, 0, 180, 0, 0, 0});
  const Kr5Kinematics kr5(X_FlangeTcp);
  const Pose X = kr5.Forward(JointsFromDegrees({0, -90, 90, 0, 90, 0}));
  EXPECT_TRUE(X.translation().isApprox(Eigen::Vector3d(0.8, 0.0, 0.825), 1e-12));
}

// A random configuration within limits, away from the wrist (A5 = 0), shoulder (wrist centre on
// the A1 axis) and elbow (arm stretched) singularities.
Joints RandomRegularConfiguration(std::mt19937_64& rng, const Kr5Kinematics& kr5) {
  const JointLimits& l = kr5.Limits();
  while (true) {
    Joints q;
    for (int i = 0; i < kNumJoints; ++i) {
      q[i] = std::uniform_real_distribution<double>(l.min[i], l.max[i])(rng);
    }
    if (std::abs(std::sin(q[4])) < 0.05) continue;
    const Pose X = kr5.ForwardFlange(q);
    const Eigen::Vector3d wc = X.translation() - Kr5Kinematics::kC4 * X.linear().col(2);
    if (std::hypot(wc.x(), wc.y()) < 0.05) continue;
    const double elbow = q[2] + std::atan2(Kr5Kinematics::kA2, Kr5Kinematics::kC3);
    if (std::abs(std::sin(elbow)) < 0.05) continue;
    return q;
  }
}

TEST(Kr5Inverse, RoundTripsForwardOnRandomConfigurations) {
  std::mt19937_64 rng(7);
  const Kr5Kinematics kr5(FromKuka({0, 0, 180, 0, 0, 0}));
  int max_solutions = 0;
  double worst_position_m = 0;
  double worst_angle_rad = 0;
  for (int trial = 0; trial < 10000; ++trial) {
    const Joints q = RandomRegularConfiguration(rng, kr5);
    const Pose X = kr5.Forward(q);
    const IkResult ik = kr5.Inverse(X, q);
    ASSERT_TRUE(ik.Reachable()) << trial << ": " << ik.reason;
    max_solutions = std::max<int>(max_solutions, static_cast<int>(ik.solutions.size()));
    for (const IkSolution& s : ik.solutions) {
      ASSERT_TRUE(kr5.Limits().Contains(s.q));
      const Pose back = kr5.Forward(s.q);
      worst_position_m = std::max(worst_position_m, (back.translation() - X.translation()).norm());
      worst_angle_rad = std::max(worst_angle_rad, RotationAngleBetween(back.linear(), X.linear()));
      ASSERT_LT((back.translation() - X.translation()).norm(), kRoundTripPosition) << trial;
      ASSERT_LT(RotationAngleBetween(back.linear(), X.linear()), kRoundTripAngle) << trial;
    }
    // The configuration we started from is one of them, and the nearest.
    ASSERT_TRUE(ik.nearest.has_value());
    const Joints& nearest = ik.solutions[*ik.nearest].q;
    ASSERT_LT((nearest - q).cwiseAbs().maxCoeff(), kRoundTripAngle) << trial;
  }
  // With A4 and A6 spanning 700 deg, many poses have more than the eight branches.
  EXPECT_GT(max_solutions, 8);
  std::printf(
      "IK round trip over 10000 configurations: worst position error %.3g m, worst "
      "rotation error %.3g rad, up to %d solutions per pose\n",
      worst_position_m, worst_angle_rad, max_solutions);
}

TEST(Kr5Inverse, FindsAllEightBranchesWhereTheyExist) {
  // The wrist centre 0.67 m from the A1 axis: the back branches (A1 turned by 180 deg, the arm
  // reaching over) reach it too.
  const Kr5Kinematics kr5;
  const Joints q = JointsFromDegrees({60, -100, 130, 20, 50, 30});
  const Pose X = kr5.ForwardFlange(q);
  const std::vector<IkSolution> all = kr5.InverseFlangeAllBranches(X, std::nullopt);
  ASSERT_EQ(all.size(), 8u);
  std::set<int> branches;
  for (const IkSolution& s : all) {
    branches.insert(s.branch.Index());
    const Pose back = kr5.ForwardFlange(s.q);
    EXPECT_LT((back.translation() - X.translation()).norm(), kRoundTripPosition) << s.branch.Name();
    EXPECT_LT(RotationAngleBetween(back.linear(), X.linear()), kRoundTripAngle) << s.branch.Name();
  }
  EXPECT_EQ(branches.size(), 8u);
  // Eight different configurations, not one found eight times.
  for (std::size_t i = 0; i < all.size(); ++i) {
    for (std::size_t j = i + 1; j < all.size(); ++j) {
      EXPECT_GT((all[i].q - all[j].q).cwiseAbs().maxCoeff(), 1e-3)
          << all[i].branch.Name() << " vs " << all[j].branch.Name();
    }
  }
  // And the one we started from is among them.
  EXPECT_TRUE(std::any_of(all.begin(), all.end(), [&](const IkSolution& s) {
    return (s.q - q).cwiseAbs().maxCoeff() < 1e-9;
  }));

  // Across random poses, every branch the analytic solution gives either lies within the limits
  // (and Inverse() returns it) or violates one; on many poses all eight are within limits.
  std::mt19937_64 rng(11);
  int poses_with_eight = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Joints qr = RandomRegularConfiguration(rng, kr5);
    const Pose Xr = kr5.ForwardFlange(qr);
    const IkResult ik = kr5.Inverse(Xr);
    std::set<int> found;
    for (const IkSolution& s : ik.solutions) found.insert(s.branch.Index());
    std::set<int> expected;
    for (const IkSolution& s : kr5.InverseFlangeAllBranches(Xr, std::nullopt)) {
      Joints wrapped = s.q;
      bool in_limits = true;
      for (int i = 0; i < kNumJoints; ++i) {
        bool any = false;
        for (int k = -1; k <= 1; ++k) {
          const double v = wrapped[i] + 2 * kPi * k;
          any = any || (v >= kr5.Limits().min[i] - 1e-9 && v <= kr5.Limits().max[i] + 1e-9);
        }
        in_limits = in_limits && any;
      }
      if (in_limits) expected.insert(s.branch.Index());
    }
    ASSERT_EQ(found, expected) << trial;
    if (found.size() == 8) ++poses_with_eight;
  }
  EXPECT_GT(poses_with_eight, 0);
}

TEST(Kr5Inverse, OutOfReachSaysSo) {
  const Kr5Kinematics kr5;
  const IkResult ik = kr5.Inverse(FromKuka({2500, 0, 400, 0, 0, 180}));
  EXPECT_FALSE(ik.Reachable());
  EXPECT_EQ(ik.failure, IkFailure::kOutOfReach);
  EXPECT_NE(ik.reason.find("out of reach"), std::string::npos) << ik.reason;
}

TEST(Kr5Inverse, JointLimitsSaySo) {
  // Straight behind the robot, low: only reachable with A1 = 180 deg (limit 155) or by leaning
  // A2 over backwards past its limit.
  const Kr5Kinematics kr5;
  const IkResult ik = kr5.Inverse(FromKuka({-700, 0, 300, 0, 0, 180}));
  EXPECT_FALSE(ik.Reachable());
  EXPECT_EQ(ik.failure, IkFailure::kJointLimits);
  EXPECT_NE(ik.reason.find("outside"), std::string::npos) << ik.reason;
}

TEST(Kr5Inverse, WristSingularityKeepsA4FromTheReference) {
  const Kr5Kinematics kr5;
  const Joints home = JointsFromDegrees({0, -90, 90, 25, 0, 0});  // A5 = 0: singular
  const Pose X = kr5.ForwardFlange(home);
  const IkResult ik = kr5.Inverse(X, home);
  ASSERT_TRUE(ik.Reachable()) << ik.reason;
  const Joints& q = ik.solutions[*ik.nearest].q;
  EXPECT_NEAR(q[3], home[3], 1e-9);
  const Pose back = kr5.ForwardFlange(q);
  EXPECT_LT((back.translation() - X.translation()).norm(), 1e-9);
  EXPECT_LT(RotationAngleBetween(back.linear(), X.linear()), 1e-9);
}

TEST(Kr5Inverse, NearTheWristSingularity) {
  // A5 just off zero: the wrist solution is ill-conditioned but must still reproduce the pose.
  const Kr5Kinematics kr5(FromKuka({0, 0, 180, 90, 0, 0}));
  for (const double a5 : {1e-3, 1e-5, 1e-7, 1e-9, 1e-11, 0.0, -1e-8}) {
    const Joints q = (Joints() << 0.3, -1.4, 1.7, 0.4, a5, -0.2).finished();
    const Pose X = kr5.Forward(q);
    const IkResult ik = kr5.Inverse(X, q);
    ASSERT_TRUE(ik.Reachable()) << a5;
    for (const IkSolution& s : ik.solutions) {
      const Pose back = kr5.Forward(s.q);
      EXPECT_LT((back.translation() - X.translation()).norm(), 1e-6) << a5;
      EXPECT_LT(RotationAngleBetween(back.linear(), X.linear()), 1e-6) << a5;
    }
  }
}

TEST(Kr5Inverse, ShoulderSingularityKeepsA1FromTheReference) {
  // The wrist centre on the A1 axis: flange straight above it, pointing up.
  const Kr5Kinematics kr5;
  const Pose X = MakePose({0.0, 0.0, 1.2 + Kr5Kinematics::kC4}, Eigen::Matrix3d::Identity());
  const Joints near = JointsFromDegrees({40, -100, 60, 0, 30, 0});
  const IkResult ik = kr5.Inverse(X, near);
  ASSERT_TRUE(ik.Reachable()) << ik.reason;
  for (const IkSolution& s : ik.solutions) {
    const Pose back = kr5.ForwardFlange(s.q);
    EXPECT_LT((back.translation() - X.translation()).norm(), 1e-9) << s.branch.Name();
    EXPECT_LT(RotationAngleBetween(back.linear(), X.linear()), 1e-9) << s.branch.Name();
  }
  const double a1 = ik.solutions[*ik.nearest].q[0];
  EXPECT_NEAR(std::abs(WrapAngle(a1 - near[0])), 0.0, 1e-9);
}

TEST(Kr5Inverse, StretchedArmHasNoDuplicateElbows) {
  // A3 with the forearm in line with the upper arm: elbow up and down coincide.
  const Kr5Kinematics kr5;
  const double a3 = -std::atan2(Kr5Kinematics::kA2, Kr5Kinematics::kC3);  // ~ +10.95 deg
  const Joints q = (Joints() << 0.2, -0.9, a3, 0.3, 0.8, 0.1).finished();
  const std::vector<IkSolution> all = kr5.InverseFlangeAllBranches(kr5.ForwardFlange(q), q);
  for (std::size_t i = 0; i < all.size(); ++i) {
    for (std::size_t j = i + 1; j < all.size(); ++j) {
      EXPECT_GT((all[i].q - all[j].q).cwiseAbs().maxCoeff(), 1e-6)
          << all[i].branch.Name() << " vs " << all[j].branch.Name();
    }
  }
}

TEST(Kr5Inverse, NonFiniteInputsAreRefused) {
  const Kr5Kinematics kr5;
  const Pose good = kr5.ForwardFlange(JointsFromDegrees({0, -90, 90, 0, 90, 0}));
  Joints bad_near = Joints::Zero();
  bad_near[3] = std::nan("");
  EXPECT_THROW(kr5.Inverse(good, bad_near), Error);
  Pose bad = good;
  bad.translation().x() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(kr5.Inverse(bad), Error);
}

TEST(Kr5Inverse, NearestPrefersTheQuickestMove) {
  // A6 may be +170 or -190 deg for the same pose; from A6 = -100 the quicker is -190.
  const Kr5Kinematics kr5;
  const Joints target = JointsFromDegrees({10, -80, 100, 0, 45, 170});
  const Joints from = JointsFromDegrees({10, -80, 100, 0, 45, -100});
  const IkResult ik = kr5.Inverse(kr5.ForwardFlange(target), from);
  ASSERT_TRUE(ik.nearest.has_value());
  EXPECT_NEAR(RadToDeg(ik.solutions[*ik.nearest].q[5]), -190.0, 1e-6);
}

TEST(JointLimits, Kr5ArcDatasheet) {
  const JointLimits l = JointLimits::Kr5Arc();
  EXPECT_NEAR(RadToDeg(l.min[1]), -180, 1e-12);
  EXPECT_NEAR(RadToDeg(l.max[2]), 158, 1e-12);
  EXPECT_NEAR(RadToDeg(l.max_velocity[5]), 721, 1e-12);
  EXPECT_EQ(l.FirstViolation(JointsFromDegrees({0, -90, 90, 0, 90, 0})), -1);
  EXPECT_EQ(l.FirstViolation(JointsFromDegrees({0, -90, 170, 0, 90, 0})), 2);
}

}  // namespace
}  // namespace binpick::hw

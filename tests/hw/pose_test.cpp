#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include <binpick/hw/pose.hpp>

namespace binpick::hw {
namespace {

constexpr double kRotationTolerance = 1e-9;  // rad

Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

TEST(KukaAngles, KnownRotations) {
  // A about z, B about y, C about x, applied as Rz(A) * Ry(B) * Rx(C).
  const Pose X = FromKuka({100, -200, 300, 90, 0, 0});
  EXPECT_NEAR(X.translation().x(), 0.1, 1e-12);
  EXPECT_NEAR(X.translation().y(), -0.2, 1e-12);
  EXPECT_NEAR(X.translation().z(), 0.3, 1e-12);
  EXPECT_TRUE(X.linear().col(0).isApprox(Eigen::Vector3d::UnitY(), 1e-12));  // x turned onto y
  const Pose Y = FromKuka({0, 0, 0, 0, 90, 0});
  EXPECT_TRUE(Y.linear().col(2).isApprox(Eigen::Vector3d::UnitX(), 1e-12));  // z turned onto x
  const Pose Z = FromKuka({0, 0, 0, 0, 0, 180});
  EXPECT_TRUE(Z.linear().col(2).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));  // pointing down
  // The composition order: Rz first (outermost).
  const Pose W = FromKuka({0, 0, 0, 90, 90, 0});
  EXPECT_TRUE(W.linear().col(2).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
}

TEST(KukaAngles, RoundTripRandomRotations) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> mm(-2000, 2000);
  for (int i = 0; i < 10000; ++i) {
    const Pose X = MakePose(Eigen::Vector3d(mm(rng), mm(rng), mm(rng)) * 1e-3, RandomRotation(rng));
    const KukaPose k = ToKuka(X);
    EXPECT_GE(k.b_deg, -90.0);
    EXPECT_LE(k.b_deg, 90.0);
    EXPECT_GT(k.a_deg, -180.0);
    EXPECT_LE(k.a_deg, 180.0);
    const Pose back = FromKuka(k);
    ASSERT_LT(RotationAngleBetween(X.linear(), back.linear()), kRotationTolerance) << i;
    ASSERT_LT((X.translation() - back.translation()).norm(), 1e-12) << i;
  }
}

TEST(KukaAngles, RoundTripAtTheSingularity) {
  // B = +-90 deg exactly, and within a hair of it, with arbitrary A and C.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> angle(-180, 180);
  // Including the band just off the singularity where A and C come from tiny matrix entries.
  for (const double b : {90.0, -90.0, 90.0 - 1e-12, 90.0 - 1e-9, -90.0 + 1e-9, 90.0 - 1e-7,
                         -90.0 + 1e-7, 89.99999, -89.99999, 89.9999, -89.9999, 89.9}) {
    for (int i = 0; i < 500; ++i) {
      const KukaPose in{1, 2, 3, angle(rng), b, angle(rng)};
      const Pose X = FromKuka(in);
      const KukaPose out = ToKuka(X);
      EXPECT_NEAR(out.b_deg, b, 1e-4);
      ASSERT_LT(RotationAngleBetween(X.linear(), FromKuka(out).linear()), kRotationTolerance)
          << "A " << in.a_deg << " B " << b << " C " << in.c_deg;
    }
  }
  // At the singularity A is 0 and C carries the rotation.
  const KukaPose k = ToKuka(FromKuka({0, 0, 0, 30, 90, 10}));
  EXPECT_DOUBLE_EQ(k.a_deg, 0.0);
  EXPECT_NEAR(k.c_deg, -20.0, 1e-9);  // Rz(30) Ry(90) Rx(10) = Ry(90) Rx(10 - 30)
}

TEST(KukaAngles, NonFinitePosesGiveNan) {
  Pose X = FromKuka({1, 2, 3, 10, 20, 30});
  X.linear()(0, 0) = std::nan("");
  const KukaPose k = ToKuka(X);
  EXPECT_TRUE(std::isnan(k.x_mm) && std::isnan(k.a_deg) && std::isnan(k.b_deg) &&
              std::isnan(k.c_deg));
}

TEST(KukaAngles, UniqueAwayFromSingularity) {
  const KukaPose in{812.31, -20.05, 402.10, 150.0, 30.0, -170.0};
  const KukaPose out = ToKuka(FromKuka(in));
  EXPECT_NEAR(out.x_mm, in.x_mm, 1e-9);
  EXPECT_NEAR(out.a_deg, in.a_deg, 1e-9);
  EXPECT_NEAR(out.b_deg, in.b_deg, 1e-9);
  EXPECT_NEAR(out.c_deg, in.c_deg, 1e-9);
}

TEST(Interpolate, EndpointsAndMidpoint) {
  const Pose X_0 = FromKuka({0, 0, 0, 0, 0, 0});
  const Pose X_1 = FromKuka({100, 200, -300, 90, 0, 0});
  EXPECT_TRUE(Interpolate(X_0, X_1, 0.0).isApprox(X_0, 1e-12));
  EXPECT_TRUE(Interpolate(X_0, X_1, 1.0).isApprox(X_1, 1e-12));
  const Pose mid = Interpolate(X_0, X_1, 0.5);
  EXPECT_TRUE(mid.translation().isApprox(Eigen::Vector3d(0.05, 0.1, -0.15), 1e-12));
  const KukaPose k = ToKuka(mid);
  EXPECT_NEAR(k.a_deg, 45.0, 1e-9);
  EXPECT_NEAR(k.b_deg, 0.0, 1e-9);
  EXPECT_NEAR(k.c_deg, 0.0, 1e-9);
}

TEST(Interpolate, TakesTheShorterArc) {
  // A from 170 to -170 deg: the short way is 20 deg through 180, not 340 through 0.
  const Pose X_0 = FromKuka({0, 0, 0, 170, 0, 0});
  const Pose X_1 = FromKuka({0, 0, 0, -170, 0, 0});
  const KukaPose mid = ToKuka(Interpolate(X_0, X_1, 0.5));
  EXPECT_NEAR(std::abs(mid.a_deg), 180.0, 1e-9);
  // Angles grow linearly with s (constant angular velocity).
  const double quarter = RotationAngleBetween(X_0.linear(), Interpolate(X_0, X_1, 0.25).linear());
  EXPECT_NEAR(RadToDeg(quarter), 5.0, 1e-9);
}

TEST(WrapAngle, Range) {
  EXPECT_NEAR(WrapAngle(3 * kPi), kPi, 1e-12);
  EXPECT_NEAR(WrapAngle(-kPi), kPi, 1e-12);
  EXPECT_NEAR(WrapAngle(-3 * kPi / 2), kPi / 2, 1e-12);
  EXPECT_NEAR(WrapAngle(0.25), 0.25, 1e-15);
}

TEST(FormatKuka, MillimetresAndDegrees) {
  EXPECT_EQ(FormatKuka({800, 0, 1005, 0, 90, -0.004}),
            "X 800.00 Y 0.00 Z 1005.00 A 0.00 B 90.00 C 0.00");  // no "-0.00"
}

}  // namespace
}  // namespace binpick::hw

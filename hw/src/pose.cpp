#include <cmath>
#include <cstdio>

#include <binpick/hw/pose.hpp>

namespace binpick::hw {

namespace {
// Below this cos(B) the A/C split is numerically meaningless: treat as B = +-90 deg.
constexpr double kGimbalCosEpsilon = 1e-9;
}  // namespace

double WrapAngle(double rad) {
  double wrapped = std::remainder(rad, 2.0 * kPi);  // in [-pi, pi]
  if (wrapped <= -kPi) wrapped += 2.0 * kPi;
  return wrapped;
}

Eigen::Matrix3d RotationFromAbc(double a_rad, double b_rad, double c_rad) {
  return (Eigen::AngleAxisd(a_rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(b_rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(c_rad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Pose MakePose(const Eigen::Vector3d& p, const Eigen::Matrix3d& R) {
  Pose X = Pose::Identity();
  X.linear() = R;
  X.translation() = p;
  return X;
}

Pose FromKuka(const KukaPose& k) {
  return MakePose(Eigen::Vector3d(k.x_mm, k.y_mm, k.z_mm) * 1e-3,
                  RotationFromAbc(DegToRad(k.a_deg), DegToRad(k.b_deg), DegToRad(k.c_deg)));
}

KukaPose ToKuka(const Pose& X) {
  const Eigen::Matrix3d& R = X.linear();
  KukaPose k;
  k.x_mm = X.translation().x() * 1e3;
  k.y_mm = X.translation().y() * 1e3;
  k.z_mm = X.translation().z() * 1e3;
  if (!X.matrix().allFinite()) {
    const double nan = std::nan("");
    return {nan, nan, nan, nan, nan, nan};
  }
  const double cos_b = std::hypot(R(0, 0), R(1, 0));
  const double b = cos_b > kGimbalCosEpsilon ? std::atan2(-R(2, 0), cos_b)
                                             : (R(2, 0) < 0.0 ? kPi / 2.0 : -kPi / 2.0);
  // At B = +-90 deg only A - C (B = +90) or A + C (B = -90) is defined: take A = 0 there.
  const double a = cos_b > kGimbalCosEpsilon ? std::atan2(R(1, 0), R(0, 0)) : 0.0;
  // C from what remains once A is undone: the second row of Rz(A)^T R = Ry(B) Rx(C) is
  // (0, cos C, -sin C) whatever B is. Unlike atan2(r32, r33), this stays exact as B nears
  // +-90 deg, where r32 and r33 vanish.
  const double sa = std::sin(a);
  const double ca = std::cos(a);
  const double c = std::atan2(sa * R(0, 2) - ca * R(1, 2), ca * R(1, 1) - sa * R(0, 1));
  // (-180, 180]: a hair above -180 (rounding in atan2) is taken as +180, so that the same
  // orientation does not print as 180 one time and -180 the next.
  auto half_open = [](double rad) {
    const double deg = RadToDeg(WrapAngle(rad));
    return deg <= -180.0 + 1e-9 ? deg + 360.0 : deg;
  };
  k.a_deg = half_open(a);
  k.b_deg = RadToDeg(b);
  k.c_deg = half_open(c);
  return k;
}

Pose Interpolate(const Pose& X_0, const Pose& X_1, double s) {
  const Eigen::Quaterniond q_0(X_0.linear());
  const Eigen::Quaterniond q_1(X_1.linear());
  const Eigen::Vector3d p = (1.0 - s) * X_0.translation() + s * X_1.translation();
  return MakePose(p, q_0.slerp(s, q_1).normalized().toRotationMatrix());
}

double RotationAngleBetween(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  return Eigen::AngleAxisd(R_a.transpose() * R_b).angle();
}

double RoundForPrinting(double value, int decimals) {
  const double scale = std::pow(10.0, decimals);
  const double rounded = std::round(value * scale) / scale;
  return rounded == 0.0 ? 0.0 : rounded;  // no "-0.00"
}

std::string FormatKuka(const KukaPose& k) {
  char text[160];
  std::snprintf(text, sizeof text, "X %.2f Y %.2f Z %.2f A %.2f B %.2f C %.2f",
                RoundForPrinting(k.x_mm, 2), RoundForPrinting(k.y_mm, 2),
                RoundForPrinting(k.z_mm, 2), RoundForPrinting(k.a_deg, 2),
                RoundForPrinting(k.b_deg, 2), RoundForPrinting(k.c_deg, 2));
  return text;
}

}  // namespace binpick::hw

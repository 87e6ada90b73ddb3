// Rigid transforms named by frames, and KUKA's X Y Z A B C.
//
// Naming (see ARCHITECTURE.md): X_AB is the pose of frame B in frame A, and poses compose as
// X_AC = X_AB * X_BC. Inside the code every pose is an Eigen::Isometry3d in metres; millimetres
// and degrees appear only at the KUKA boundary and in user-facing text, through KukaPose.
#pragma once

#include <string>

#include <Eigen/Geometry>

namespace binpick::hw {

/// A rigid transform (rotation + translation, metres). Name variables by frames: X_BaseTcp.
using Pose = Eigen::Isometry3d;

/// A pose in KUKA's convention: position in mm, orientation A, B, C in degrees with
/// R = Rz(A) * Ry(B) * Rx(C) (intrinsic Z-Y'-X''). The same numbers as RSI's RIst/RSol, KRL's
/// FRAME/POS and the teach pendant.
struct KukaPose {
  double x_mm = 0.0;
  double y_mm = 0.0;
  double z_mm = 0.0;
  double a_deg = 0.0;
  double b_deg = 0.0;
  double c_deg = 0.0;
};

/// KUKA X Y Z A B C (mm, deg) to a pose (m).
Pose FromKuka(const KukaPose& kuka);

/// A pose (m) to KUKA X Y Z A B C (mm, deg); A and C in (-180, 180], B in [-90, 90].
/// At the singularity B = +-90 deg, A and C are not unique: A is set to 0 and C carries the
/// whole rotation about the vertical, so that FromKuka(ToKuka(X)) reproduces X. A pose with a
/// non-finite entry gives all NaN.
KukaPose ToKuka(const Pose& X);

/// Rotation matrix for KUKA angles in radians: Rz(a) * Ry(b) * Rx(c).
Eigen::Matrix3d RotationFromAbc(double a_rad, double b_rad, double c_rad);

/// Pose from a translation (m) and a rotation.
Pose MakePose(const Eigen::Vector3d& p, const Eigen::Matrix3d& R = Eigen::Matrix3d::Identity());

/// Interpolates between two poses: translation linearly, rotation by spherical linear
/// interpolation along the shorter arc. s = 0 gives X_0, s = 1 gives X_1; s is not clamped.
Pose Interpolate(const Pose& X_0, const Pose& X_1, double s);

/// The angle (rad, in [0, pi]) of the rotation that takes R_a to R_b.
double RotationAngleBetween(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b);

/// Rounds to the given decimals, turning -0 into 0, for text meant for people.
double RoundForPrinting(double value, int decimals);

/// "X Y Z A B C" in mm and degrees with two decimals, for logs and the command line.
std::string FormatKuka(const KukaPose& kuka);

constexpr double kPi = 3.14159265358979323846;
constexpr double DegToRad(double deg) { return deg * (kPi / 180.0); }
constexpr double RadToDeg(double rad) { return rad * (180.0 / kPi); }

/// Wraps an angle (rad) into (-pi, pi].
double WrapAngle(double rad);

}  // namespace binpick::hw

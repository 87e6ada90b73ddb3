// The KR 5 arc as the twin simulates it: a MuJoCo model loaded from MJCF (scenes/kr5_arc.xml).
// MuJoCo's headers stay inside twin/src; nothing outside the twin sees them.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/hw/pose.hpp>

namespace binpick::twin {

/// The simulated arm's kinematics, straight from the MuJoCo model.
///
/// The model must have a body `kr5_base` (the robot base frame), hinge joints A1..A6 (KUKA's axis
/// values, in the model's angle unit), and a site `flange` (z out of the flange).
/// Not thread-safe (it owns one mjData); make one per thread.
class ArmModel {
 public:
  /// Loads the MJCF file. Throws binpick::Error with MuJoCo's message and the file name when it
  /// cannot be loaded or lacks a part named above.
  explicit ArmModel(const std::filesystem::path& mjcf);
  /// The arm of that file as built: with a real arm's errors (hw::RobotAsBuilt), which its
  /// joint values do not show.
  ArmModel(const std::filesystem::path& mjcf, const hw::RobotAsBuilt& as_built);
  ~ArmModel();
  ArmModel(ArmModel&&) noexcept;
  ArmModel& operator=(ArmModel&&) noexcept;

  /// X_BaseFlange for the joint values, by MuJoCo's forward kinematics, in the frame of the model's
  /// world: the cell's base frame, where an arm as built has its real base.
  hw::Pose FlangePose(const hw::Joints& q);

  /// The joint ranges and the speeds of JointLimits::Kr5Arc() (MJCF holds no speed limits).
  hw::JointLimits Limits() const;

  /// Warnings MuJoCo raised since loading (0 for a sound model and sound inputs).
  int WarningCount() const;

  /// The default model: scenes/kr5_arc.xml of the source tree.
  static std::filesystem::path DefaultModelPath();

 private:
  void Find(const std::filesystem::path& mjcf);  // the base, flange and joints by name

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::twin

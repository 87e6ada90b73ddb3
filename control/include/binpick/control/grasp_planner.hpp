// Where and how the tool takes a pellet and puts it into the tube, checked before the robot moves:
// reachable through the KR 5's inverse kinematics inside the safety envelope, and free of
// collisions (Bullet) along the approach, the descent and the retreat: the tool (plate, rod, cup,
// the scanner's and the camera's housings, hw::ToolSolids) against the boat's walls, the tube and
// the scanned scene (every surface the scan saw but the pellet's own). Bullet stays in the .cpp.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/hw/pose.hpp>
#include <binpick/hw/result.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>

namespace binpick::control {

struct GraspOptions {
  double press_m = 0.0;        // the cup's tip goes this far into the surface
  double max_tilt_deg = 15.0;  // from the surface's normal, away from what is in the way
  double tilt_step_deg = 5.0;
  int yaw_steps = 8;                 // turns of the tool about its axis tried (the cup is round)
  double wall_clearance_m = 0.002;   // the tool and the held pellet from the boat and the tube
  double scene_clearance_m = 0.001;  // the tool (not the cup) from what the scan saw
  double cup_clearance_m = 0.0003;   // the cup from other pellets
  double path_step_m = 0.002;        // collision samples along straight moves
  double drop_clearance_m = 0.003;   // the pellet's lower end above the tube's mouth at release
  /// A pellet's end faces before its side, whatever its posture: held by an end, it is dropped
  /// with the tool upright, the arm as it was when the laser located the mouth (a side grip
  /// drops it with the tool level, where an uncalibrated arm is off by another millimetre).
  bool end_face_first = false;
  double scene_cell_m = 0.0015;  // the scanned scene's grid
};

/// A checked grasp of one detection.
struct GraspPlan {
  perception::Detection detection;
  hw::Pose X_BaseTcp_grasp = hw::Pose::Identity();  // the cup's tip on (pressed into) the surface
  double approach_m = 0.05;                         // above the grasp along the tool's axis
  double tilt_deg = 0.0;                            // of the tool's axis from the surface normal
  double yaw_deg = 0.0;
  hw::Joints q_grasp = hw::Joints::Zero();
  /// The pellet relative to the TCP once held: the gripped surface drawn against the cup's tip.
  hw::Pose X_TcpPellet = hw::Pose::Identity();
  int poses_checked = 0;
};

struct GraspRejection {
  std::string why;  // the last reason a pose was refused
  int poses_checked = 0;
};

/// A checked drop: the pellet's axis along the tube's, its lower end just above the mouth.
struct DropPlan {
  hw::Pose X_BaseTcp = hw::Pose::Identity();
  double approach_m = 0.05;  // above it, vertically
  hw::Joints q = hw::Joints::Zero();
};

class GraspPlanner {
 public:
  GraspPlanner(const hw::CellConfig& config, GraspOptions options = {});
  ~GraspPlanner();
  GraspPlanner(const GraspPlanner&) = delete;
  GraspPlanner& operator=(const GraspPlanner&) = delete;

  /// The scanned scene the tool must keep clear of (replaces the last one).
  void SetScene(const perception::Cloud& cloud);
  /// Where the tube's mouth was found (until then the tube stands at its nominal place).
  void SetTubeMouth(const Eigen::Vector3d& mouth_Base);
  /// Where the tool goes with a pellet after a pick (the camera's view of the tube): grasps whose
  /// way there collides are refused.
  void SetTubeView(const hw::Pose& X_BaseTcp);
  /// Leaves a pellet's volume out of the scene from now on (it was picked).
  void RemoveFromScene(const perception::Detection& detection);

  /// The first collision-free, reachable grasp of the detection: square to the surface, then
  /// tilted by up to max_tilt_deg in steps, the tool turned about its axis; q_now is where the
  /// arm is (the inverse solution nearest it is the one checked).
  Result<GraspPlan, GraspRejection> PlanGrasp(const perception::Detection& detection,
                                              const hw::Joints& q_now) const;

  /// The drop of a held pellet into the tube whose mouth is at mouth_Base (localised): the pellet
  /// turned coaxial with the tube whichever surface was gripped, the tool turned about the tube's
  /// axis to the first reachable, collision-free pose nearest q_near; or why there is none.
  Result<DropPlan> PlanDrop(const GraspPlan& grasp, const Eigen::Vector3d& mouth_Base,
                            const hw::Joints& q_near) const;

  /// The tool pose from which the camera looks straight down at a point from `height_m`.
  hw::Pose CameraLookingDownAt(const Eigen::Vector3d& p_Base, double height_m) const;

  /// Whether the tool (with a held pellet, if given) at X_BaseTcp collides; the name of what it
  /// touches. For tests and diagnostics.
  std::optional<std::string> Collides(const hw::Pose& X_BaseTcp,
                                      const hw::Pose* X_TcpPellet = nullptr) const;

  const hw::Kr5Kinematics& Kinematics() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::control

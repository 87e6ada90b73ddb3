// CellWorld's state, shared by the files that implement it (cell_world.cpp: the pile's physics
// and its sleep; cell_world_suction.cpp: the cup; cell_world_views.cpp: the truth and pictures).
// Internal to the twin.
#pragma once

#include <array>
#include <cmath>
#include <mutex>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <binpick/twin/cell_world.hpp>

#include "mujoco_util.hpp"

namespace binpick::twin {

// Half of the pellet's space diagonal: the radius of the sphere that contains it.
inline double PelletHalfDiagonal(const hw::PelletConfig& p) {
  return 0.5 * std::hypot(p.diameter_m, p.length_m);
}

struct CellWorld::Impl {
  std::mutex mutex;  // Mutex(): the world's users lock it when they share it
  double held_flush_z = 0.0;
  Eigen::Vector3d held_face_P =
      Eigen::Vector3d::UnitZ();  // the gripped face's normal, pellet frame  // the held pellet's
                                 // centre along the cup's axis, at the lip
  struct Pellet {
    int body = -1;
    int geom = -1;
    int qpos = -1;  // address of the free joint in qpos (7 values)
    int dof = -1;   // ... and in qvel (6 values)
    int weld = -1;  // the suction weld's equality id
    bool asleep = false;
    bool retired = false;          // at rest in the collector: out of the simulation for good
    int calm_checks = 0;           // sleep checks in a row it has been at rest while awake
    std::array<mjtNum, 7> rest{};  // qpos while asleep
    // Its inertial properties as compiled, restored when it wakes.
    double mass = 0.0;
    std::array<mjtNum, 3> inertia{};
    std::array<mjtNum, 2> body_invweight{};
    std::array<mjtNum, 6> dof_invweight{};
  };

  hw::CellConfig config;
  PhysicsOptions physics;
  CalibrationTargets targets;
  internal::ModelPtr model;
  internal::DataPtr data;
  std::vector<Pellet> pellets;
  std::array<int, hw::kNumJoints> arm_qpos{};
  std::array<int, hw::kNumJoints> arm_dof{};
  hw::Joints arm_q = hw::Joints::Zero();
  int flange_body = -1;
  int tcp_body = -1;
  int cup_geom = -1;
  std::vector<int> robot_geoms;
  std::vector<bool> is_robot_geom;
  std::vector<bool> is_fixed_geom;
  int steps_since_check = 0;
  int check_every = 5;  // steps between sleep checks (10 ms at 2 ms)

  bool suction_on = false;
  int held = -1;
  int released = -1;  // the pellet just let go, until it is clear of the cup
  double released_at = 0.0;
  std::vector<SuctionEvent> suction_events;
  std::vector<Collision> collisions;
  std::set<std::pair<int, int>> touching;  // robot geom, other geom: pairs in contact

  double settle_time_s = 0.0;
  double settle_penetration_m = 0.0;
  bool settled = false;

  // Speed of a pellet's centre, m/s.
  double Speed(const Pellet& p) const {
    const double* v = data->qvel + p.dof;
    return std::hypot(v[0], v[1], v[2]);
  }
  double Spin(const Pellet& p) const {
    const double* w = data->qvel + p.dof + 3;
    return std::hypot(w[0], w[1], w[2]);
  }
  Eigen::Vector3d Centre(const Pellet& p) const {
    const double* c = data->xpos + 3 * p.body;
    return {c[0], c[1], c[2]};
  }

  void Sleep(Pellet& p);
  void Wake(Pellet& p);
  void SetCategory(const Pellet& p, int contype, int conaffinity) {
    model->geom_contype[p.geom] = contype;
    model->geom_conaffinity[p.geom] = conaffinity;
  }
  // One time step with the arm moving from arm_q to q_next.
  void StepOnce(const hw::Joints& q_next);
  void PutArm(const hw::Joints& q, const hw::Joints& qdot);
  void RecordCollisions();
  void UpdateSuction();
  void TrySeal();
  void CheckHold();
  void Release(const std::string& reason);
  void UpdateSleep(bool check_rest);
  double RobotDistance(const Eigen::Vector3d& c) const;
};

}  // namespace binpick::twin

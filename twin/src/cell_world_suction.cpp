// The suction cup: it seals on a face it meets, holds against the pull, shear and push on the
// pellet, and lets go (CellWorld::Impl's suction half; cell_world_impl.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "cell_layout.hpp"
#include "cell_world_impl.hpp"

namespace binpick::twin {

using namespace internal;

namespace {

std::string Newtons(double f) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f N", f);
  return text;
}

}  // namespace

void CellWorld::Impl::UpdateSuction() {
  // A pellet just let go keeps clear of the cup until it has fallen away from it: the bellows
  // extends as the vacuum goes, it does not kick the pellet sideways.
  if (released >= 0) {
    Pellet& r = pellets[static_cast<std::size_t>(released)];
    const mjData* d = data.get();
    const Eigen::Vector3d tip(d->xpos[3 * tcp_body], d->xpos[3 * tcp_body + 1],
                              d->xpos[3 * tcp_body + 2]);
    if ((Centre(r) - tip).norm() > PelletHalfDiagonal(config.pellet) + 0.003 ||
        d->time > released_at + 0.5) {
      if (!r.asleep) SetCategory(r, kAwakeBit, kAwakeAffinity);
      released = -1;
    }
  }
  if (!suction_on) return;
  if (held < 0) {
    TrySeal();
  } else {
    CheckHold();
  }
}

void CellWorld::Impl::TrySeal() {
  const mjData* d = data.get();
  const hw::Pose X_BaseTcp = PoseFrom(d->xpos + 3 * tcp_body, d->xmat + 9 * tcp_body);
  const Eigen::Vector3d tip = X_BaseTcp.translation();
  const Eigen::Vector3d cup_axis = X_BaseTcp.linear().col(2);  // out of the cup
  const SuctionOptions& s = physics.suction;
  const double r = config.pellet.diameter_m / 2;
  const double h = config.pellet.length_m / 2;
  const double r_cup = config.gripper.cup_diameter_m / 2;
  const double cos_max = std::cos(s.max_angle_rad);
  for (std::size_t i = 0; i < pellets.size(); ++i) {
    Pellet& p = pellets[i];
    const hw::Pose X_BasePellet = PoseFrom(d->xpos + 3 * p.body, d->xmat + 9 * p.body);
    if ((X_BasePellet.translation() - tip).norm() > PelletHalfDiagonal(config.pellet) + 0.005)
      continue;
    const Eigen::Vector3d tip_P = X_BasePellet.inverse() * tip;
    const Eigen::Vector3d axis_P = X_BasePellet.linear().transpose() * cup_axis;
    std::string where;
    double seal_gap = 0.0;
    Eigen::Vector3d face_P = Eigen::Vector3d::UnitZ();  // the gripped surface's outward normal
    for (const double end : {-1.0, 1.0}) {              // the flat ends, outward normals -z and +z
      const double gap = end * tip_P.z() - h;
      if (gap > s.max_gap_m || gap < -s.max_press_m) continue;
      if (-end * axis_P.z() < cos_max) continue;  // the cup must point into the face
      if (std::hypot(tip_P.x(), tip_P.y()) > r - r_cup) continue;
      where = "the end face";
      seal_gap = gap;
      face_P = Eigen::Vector3d(0, 0, end);
    }
    if (where.empty()) {  // the curved side
      const double rho = std::hypot(tip_P.x(), tip_P.y());
      const double gap = rho - r;
      if (rho > 1e-9 && gap <= s.max_gap_m && gap >= -s.max_press_m &&
          std::abs(tip_P.z()) <= h - r_cup) {
        const Eigen::Vector3d inward(-tip_P.x() / rho, -tip_P.y() / rho, 0.0);
        if (axis_P.dot(inward) >= cos_max) {
          where = "the side";
          seal_gap = gap;
          face_P = Eigen::Vector3d(tip_P.x() / rho, tip_P.y() / rho, 0.0);
        }
      }
    }
    if (where.empty()) continue;
    if (p.asleep) Wake(p);
    // The weld holds the pellet where it is relative to the cup; along the cup's axis the
    // bellows then draws it in to the lip (the gripped surface at the tip), see CheckHold.
    const hw::Pose X_TcpPellet = X_BaseTcp.inverse() * X_BasePellet;
    mjtNum* eq = model->eq_data + mjNEQDATA * p.weld;
    std::fill_n(eq, 3, 0.0);  // anchor
    for (int j = 0; j < 3; ++j) eq[3 + j] = X_TcpPellet.translation()[j];
    const Eigen::Quaterniond q(X_TcpPellet.linear());
    eq[6] = q.w();
    eq[7] = q.x();
    eq[8] = q.y();
    eq[9] = q.z();
    eq[10] = 1.0;  // torque scale
    held_flush_z = X_TcpPellet.translation().z() - seal_gap;
    held_face_P = face_P;
    model->eq_active[p.weld] = 1;
    SetCategory(p, kHeldBit, kHeldAffinity);
    held = static_cast<int>(i);
    suction_events.push_back({d->time, held, true, "sealed on " + where});
    return;
  }
}

void CellWorld::Impl::CheckHold() {
  const mjData* d = data.get();
  const Pellet& p = pellets[static_cast<std::size_t>(held)];
  // The bellows: along the cup's axis the pellet may be pushed towards the cup (the bellows
  // compresses, up to max_press) without a force; pulled away, it hangs at the lip.
  {
    const hw::Pose X_BaseTcp = PoseFrom(d->xpos + 3 * tcp_body, d->xmat + 9 * tcp_body);
    const hw::Pose X_BasePellet = PoseFrom(d->xpos + 3 * p.body, d->xmat + 9 * p.body);
    const double z_now = (X_BaseTcp.inverse() * X_BasePellet).translation().z();
    mjtNum& target = model->eq_data[mjNEQDATA * p.weld + 5];
    if (z_now < target) {
      target = std::max(z_now, held_flush_z - physics.suction.max_press_m);
    } else {
      // Drawn in to the lip at the bellows' pace, not in one step.
      target = std::max(held_flush_z, target - 0.02 * model->opt.timestep);
    }
  }
  // The weld's rows (world frame) as mj_step solved them: minus the force on the pellet.
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();
  int row = 0;
  for (int i = 0; i < d->nefc; ++i) {
    if (d->efc_type[i] != mjCNSTR_EQUALITY || d->efc_id[i] != p.weld) continue;
    if (row < 3) {
      force[row] = -d->efc_force[i];
    } else if (row < 6) {
      torque[row - 3] = -d->efc_force[i];
    }
    ++row;
  }
  const Eigen::Matrix3d R = PoseFrom(d->xpos + 3 * tcp_body, d->xmat + 9 * tcp_body).linear();
  const Eigen::Vector3d axis = R.col(2);
  const SuctionOptions& s = physics.suction;
  const double r_cup = config.gripper.cup_diameter_m / 2;
  const double hold = s.vacuum_pa * hw::kPi * r_cup * r_cup;
  const double pull = -force.dot(axis);  // away from the cup
  const double shear = (force - force.dot(axis) * axis).norm();
  const double moment = (torque - torque.dot(axis) * axis).norm();
  std::string reason;
  // The cup pushing the pellet (against what it lies on, the bellows compressing) does not break
  // the seal, whatever moments the contacts under the pellet make of it.
  // Pushed harder than the bellows bears (the pellet squeezed against something the arm drives
  // it into), the cup slips off instead: the driven arm would otherwise crush it without limit.
  if (pull < -0.05 && -pull < 5 * hold) return;
  // Hanging from the cup, the pellet turns until the gripped face lies flat on the lip (the cup
  // axis along the face's inward normal), about the lip, at the bellows' pace.
  bool held_touches = false;  // the held pellet against anything: not turned then
  for (int i = 0; i < d->ncon && !held_touches; ++i) {
    const mjContact& c = d->contact[i];
    held_touches = c.dist < 0 && (c.geom1 == p.geom || c.geom2 == p.geom);
  }
  if (pull >= -0.05 && !held_touches) {
    mjtNum* eq = model->eq_data + mjNEQDATA * p.weld;
    Eigen::Quaterniond q(eq[6], eq[7], eq[8], eq[9]);
    const Eigen::Vector3d n_T = q.toRotationMatrix() * held_face_P;
    const Eigen::Vector3d want(0, 0, -1);
    const double angle = std::acos(std::clamp(n_T.dot(want), -1.0, 1.0));
    if (angle > 1e-5) {
      const double step = std::min(angle, 1.0 * model->opt.timestep);  // 1 rad/s
      Eigen::Vector3d about = n_T.cross(want);
      if (about.norm() < 1e-9) about = n_T.unitOrthogonal();
      const Eigen::AngleAxisd turn(step, about.normalized());
      q = Eigen::Quaterniond(turn) * q;
      q.normalize();
      Eigen::Vector3d pos(eq[3], eq[4], eq[5]);
      const Eigen::Vector3d turned = turn * pos;
      held_flush_z += turned.z() - pos.z();
      for (int j = 0; j < 3; ++j) eq[3 + j] = turned[j];
      eq[6] = q.w();
      eq[7] = q.x();
      eq[8] = q.y();
      eq[9] = q.z();
    }
  }
  if (pull < -0.05) {
    Release("pushed off: " + Newtons(-pull) + " against the cup");
    return;
  }
  if (pull > hold) {
    reason = "pulled off: " + Newtons(pull) + " over the " + Newtons(hold) + " the vacuum holds";
  } else if (shear > s.friction * (hold - std::max(0.0, pull))) {
    reason = "slid off: " + Newtons(shear) + " of shear";
  } else if (moment > hold * r_cup / 2) {
    char text[64];
    std::snprintf(text, sizeof text, "peeled off: %.1f N mm about the rim", moment * 1e3);
    reason = text;
  }
  if (!reason.empty()) Release(reason);
}

void CellWorld::Impl::Release(const std::string& reason) {
  if (held < 0) return;
  Pellet& p = pellets[static_cast<std::size_t>(held)];
  model->eq_active[p.weld] = 0;
  released = held;  // in the held category (not touching the robot) until it is clear
  released_at = data->time;
  suction_events.push_back({data->time, held, false, reason});
  held = -1;
}

}  // namespace binpick::twin

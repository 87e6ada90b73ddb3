#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>
#include <set>
#include <sstream>
#include <utility>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/png.hpp>
#include <binpick/twin/arm_model.hpp>
#include <binpick/twin/cell_world.hpp>

#include "cell_layout.hpp"
#include "cell_world_impl.hpp"
#include "mujoco_util.hpp"
#include "offscreen_renderer.hpp"
#include "world_access.hpp"

namespace binpick::twin {

namespace {

using namespace internal;

// Distance from point p to the segment a-b.
double SegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                       const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double s = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + s * ab - p).norm();
}

// A sleeping pellet is this much heavier, so that what touches it cannot move it within a step.
constexpr double kAsleepMassFactor = 1000.0;

}  // namespace

std::string_view ToString(PelletLocation location) {
  switch (location) {
    case PelletLocation::kBoat:
      return "boat";
    case PelletLocation::kHeld:
      return "held";
    case PelletLocation::kTube:
      return "tube";
    case PelletLocation::kCollector:
      return "collector";
    case PelletLocation::kMouth:
      return "mouth";
    case PelletLocation::kLost:
      return "lost";
  }
  return "?";
}

void CellWorld::Impl::Sleep(Pellet& p) {
  mjModel* m = model.get();
  const double k = kAsleepMassFactor;
  m->body_mass[p.body] = p.mass * k;
  for (int j = 0; j < 3; ++j)
    m->body_inertia[3 * p.body + j] = p.inertia[static_cast<std::size_t>(j)] * k;
  for (int j = 0; j < 2; ++j)
    m->body_invweight0[2 * p.body + j] = p.body_invweight[static_cast<std::size_t>(j)] / k;
  for (int j = 0; j < 6; ++j)
    m->dof_invweight0[p.dof + j] = p.dof_invweight[static_cast<std::size_t>(j)] / k;
  // Held up against gravity: it rests on nothing, since it touches nothing fixed or asleep. The
  // force goes straight onto its free joint's dofs (world-frame force at the body's origin, and
  // the moment of the centre of mass's offset in the body's frame): as an applied body force
  // (xfrc_applied) MuJoCo turned it into joint forces through a Jacobian over every dof, each
  // step, for each sleeping pellet - a seventh of a clearing's time.
  const Eigen::Vector3d force =
      -p.mass * k * Eigen::Vector3d(m->opt.gravity[0], m->opt.gravity[1], m->opt.gravity[2]);
  const Eigen::Matrix3d R_WorldBody =
      PoseFrom(data->xpos + 3 * p.body, data->xmat + 9 * p.body).linear();
  const Eigen::Vector3d p_BodyCom(m->body_ipos[3 * p.body], m->body_ipos[3 * p.body + 1],
                                  m->body_ipos[3 * p.body + 2]);
  const Eigen::Vector3d moment_Body = p_BodyCom.cross(R_WorldBody.transpose() * force);
  for (int j = 0; j < 3; ++j) {
    data->qfrc_applied[p.dof + j] = force[j];
    data->qfrc_applied[p.dof + 3 + j] = moment_Body[j];
  }
  std::copy_n(data->qpos + p.qpos, 7, p.rest.begin());
  std::fill_n(data->qvel + p.dof, 6, 0.0);
  SetCategory(p, kAsleepBit, kAsleepAffinity);
  p.asleep = true;
  p.calm_checks = 0;
}

void CellWorld::Impl::Wake(Pellet& p) {
  mjModel* m = model.get();
  m->body_mass[p.body] = p.mass;
  for (int j = 0; j < 3; ++j)
    m->body_inertia[3 * p.body + j] = p.inertia[static_cast<std::size_t>(j)];
  for (int j = 0; j < 2; ++j)
    m->body_invweight0[2 * p.body + j] = p.body_invweight[static_cast<std::size_t>(j)];
  for (int j = 0; j < 6; ++j)
    m->dof_invweight0[p.dof + j] = p.dof_invweight[static_cast<std::size_t>(j)];
  std::fill_n(data->qfrc_applied + p.dof, 6, 0.0);
  SetCategory(p, kAwakeBit, kAwakeAffinity);
  p.asleep = false;
  p.calm_checks = 0;
}

void CellWorld::Impl::PutArm(const hw::Joints& q, const hw::Joints& qdot) {
  for (int i = 0; i < hw::kNumJoints; ++i) {
    data->qpos[arm_qpos[static_cast<std::size_t>(i)]] = q[i];
    data->qvel[arm_dof[static_cast<std::size_t>(i)]] = qdot[i];
  }
}

double CellWorld::Impl::RobotDistance(const Eigen::Vector3d& c) const {
  const mjModel* m = model.get();
  const mjData* d = data.get();
  double nearest = std::numeric_limits<double>::infinity();
  for (const int g : robot_geoms) {
    const Eigen::Vector3d centre(d->geom_xpos[3 * g], d->geom_xpos[3 * g + 1],
                                 d->geom_xpos[3 * g + 2]);
    const int type = m->geom_type[g];
    const bool round = type == mjGEOM_CAPSULE || type == mjGEOM_CYLINDER;
    // What is measured below lies within a sphere about the centre (for a cylinder, the capsule
    // it is measured as): no nearer than that sphere, it cannot be the nearest (most of the arm,
    // for most pellets, at every step). The same distance comes out, sooner.
    const double bound = round ? m->geom_size[3 * g + 1] + m->geom_size[3 * g] : m->geom_rbound[g];
    if ((c - centre).norm() - bound >= nearest) continue;
    double distance = 0.0;
    if (round) {
      const Eigen::Vector3d axis(d->geom_xmat[9 * g + 2], d->geom_xmat[9 * g + 5],
                                 d->geom_xmat[9 * g + 8]);
      const double half = m->geom_size[3 * g + 1];
      // For a cylinder this underestimates the distance past its rims: it wakes early.
      const double radius = m->geom_size[3 * g];
      distance = SegmentDistance(c, centre - half * axis, centre + half * axis) - radius;
    } else {
      distance = (c - centre).norm() - m->geom_rbound[g];
    }
    nearest = std::min(nearest, distance);
  }
  return nearest;
}

void CellWorld::Impl::StepOnce(const hw::Joints& q_next) {
  const double dt = model->opt.timestep;
  PutArm(arm_q, (q_next - arm_q) / dt);
  // With every pellet asleep and none on the cup nothing is simulated: the arm is driven and
  // sleeping pellets are held still. The step then needs only where the geoms are and what
  // touches what (collisions, sealing, waking); the dynamics and the solver are skipped. The
  // first pellet to wake brings the full step back.
  const bool quiet =
      physics.sleep && held < 0 &&
      std::all_of(pellets.begin(), pellets.end(), [](const Pellet& p) { return p.asleep; });
  if (quiet) {
    mj_kinematics(model.get(), data.get());
    mj_collision(model.get(), data.get());
    data->time += dt;
  } else {
    const double before = data->time;
    mj_step(model.get(), data.get());
    // MuJoCo resets the whole simulation when it finds it unstable (a huge or NaN
    // acceleration): the pile would silently be back where it was dropped from, or, unstable
    // from the start, never leave time 0 - a loop that waits for the pile to settle would wait
    // for ever. Time must advance, and the state stay finite.
    const bool finite =
        std::all_of(data->qpos, data->qpos + model->nq,
                    [](mjtNum x) { return std::isfinite(x); }) &&
        std::all_of(data->qvel, data->qvel + model->nv, [](mjtNum x) { return std::isfinite(x); });
    if (!(data->time > before) || !finite) {
      throw Error("twin: the simulation " +
                  std::string(!finite ? "state is not finite" : "time stopped advancing") + " at " +
                  std::to_string(before) +
                  " s (MuJoCo: " + std::to_string(data->warning[mjWARN_BADQACC].number) +
                  " bad accelerations, " + std::to_string(data->warning[mjWARN_BADQPOS].number) +
                  " bad positions); the world is no longer valid. Likely causes, in the "
                  "configuration: a mount far from the flange (calibration.X_FlangeTcp, "
                  "X_FlangeCamera, X_FlangeScanner), robot.home_deg, or the pellet's or the "
                  "boat's size");
    }
  }
  // What mj_step computed (contacts, constraint forces) belongs to the state before it
  // integrated: look at them now, then pin what does not move.
  RecordCollisions();
  UpdateSuction();
  for (Pellet& p : pellets) {
    if (!p.asleep) continue;
    std::copy(p.rest.begin(), p.rest.end(), data->qpos + p.qpos);
    std::fill_n(data->qvel + p.dof, 6, 0.0);
  }
  arm_q = q_next;
  PutArm(arm_q, hw::Joints::Zero());
  if (physics.sleep) {
    const bool check_rest = ++steps_since_check >= check_every;
    if (check_rest) steps_since_check = 0;
    UpdateSleep(check_rest);
  }
}

void CellWorld::Impl::RecordCollisions() {
  const mjModel* m = model.get();
  const mjData* d = data.get();
  std::set<std::pair<int, int>> now;
  std::vector<std::pair<std::pair<int, int>, double>> started;
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    if (c.dist >= 0) continue;
    int robot = -1;
    int other = -1;
    if (is_robot_geom[static_cast<std::size_t>(c.geom1)]) {
      robot = c.geom1;
      other = c.geom2;
    } else if (is_robot_geom[static_cast<std::size_t>(c.geom2)]) {
      robot = c.geom2;
      other = c.geom1;
    } else {
      continue;
    }
    // The cup touching a pellet is how picking works, not a collision.
    if (robot == cup_geom && !is_fixed_geom[static_cast<std::size_t>(other)]) continue;
    const std::pair<int, int> pair{robot, other};
    if (now.insert(pair).second && !touching.count(pair)) started.push_back({pair, -c.dist});
  }
  for (const auto& [pair, depth] : started) {
    const char* robot_name = mj_id2name(m, mjOBJ_GEOM, pair.first);
    const char* other_name = mj_id2name(m, mjOBJ_GEOM, pair.second);
    collisions.push_back({d->time, robot_name ? robot_name : "robot",
                          other_name ? other_name : "geom " + std::to_string(pair.second), depth});
  }
  touching = std::move(now);
}

void CellWorld::Impl::UpdateSleep(bool check_rest) {
  // Pellets whose bounding spheres come within the wake distance of each other.
  const double reach = 2 * PelletHalfDiagonal(config.pellet) + physics.wake_distance_m;
  const int calm_checks_to_sleep = static_cast<int>(
      std::ceil(physics.sleep_after_s / (check_every * model->opt.timestep) - 1e-9));
  // What moves wakes what sleeps near it: the robot every step (it is fast), moving pellets at
  // each check.
  std::vector<Eigen::Vector3d> moving;
  std::vector<double> moving_reach;
  if (check_rest) {
    for (std::size_t i = 0; i < pellets.size(); ++i) {
      Pellet& p = pellets[i];
      if (p.asleep) continue;
      const double speed = Speed(p);
      const bool calm =
          speed < physics.sleep_speed_mps && Spin(p) < 0.2 && static_cast<int>(i) != held;
      if (speed >= physics.wake_speed_mps || static_cast<int>(i) == held) {
        moving.push_back(Centre(p));
        // A fast pellet (one falling into the collector) covers ground between two checks: it
        // wakes what it could reach before the next one.
        moving_reach.push_back(reach + 2.0 * speed * check_every * model->opt.timestep);
      }
      p.calm_checks = calm ? p.calm_checks + 1 : 0;
    }
  }
  // What has fallen out of the tube's lower end into the collector is caught there: it leaves the
  // simulation at once, touching nothing again, so that a filling collector neither costs time
  // nor throws back what falls onto it.
  const Eigen::Vector3d tube_end =
      config.tube.X_BaseTube * Eigen::Vector3d(0, 0, -config.tube.length_m - kCollectorGap - 0.015);
  for (Pellet& p : pellets) {
    if (p.retired || static_cast<int>(&p - pellets.data()) == held) continue;
    const Eigen::Vector3d c = Centre(p);
    if (c.z() < tube_end.z() && std::abs(c.x() - tube_end.x()) < kCollectorWidth / 2 &&
        std::abs(c.y() - tube_end.y()) < kCollectorWidth / 2) {
      if (!p.asleep) Sleep(p);
      p.retired = true;
      SetCategory(p, 0, 0);
    }
  }
  const double robot_reach = 0.5 * config.pellet.diameter_m + physics.wake_distance_m;
  for (std::size_t i = 0; i < pellets.size(); ++i) {
    Pellet& p = pellets[i];
    // The robot's distance decides something every step for a sleeping pellet, and only at a
    // check for an awake one.
    if (!p.asleep && !(check_rest && p.calm_checks >= calm_checks_to_sleep)) continue;
    if (p.retired) continue;  // in the collector: nothing reaches it any more
    const Eigen::Vector3d c = Centre(p);
    const bool robot_near = RobotDistance(c) < PelletHalfDiagonal(config.pellet) + robot_reach;
    if (p.asleep) {
      bool wake = robot_near;
      for (std::size_t k = 0; !wake && k < moving.size(); ++k)
        wake = (moving[k] - c).squaredNorm() < moving_reach[k] * moving_reach[k];
      if (wake) Wake(p);
    } else if (!robot_near) {
      Sleep(p);
    }
  }
}

CellWorld::CellWorld(const hw::CellConfig& config, const std::vector<hw::Pose>& X_BasePellets,
                     PhysicsOptions physics, CalibrationTargets targets)
    : impl_(std::make_unique<Impl>()) {
  Impl& w = *impl_;
  w.config = config;
  w.physics = physics;
  w.targets = std::move(targets);
  const internal::SolverSizes sizes = internal::SolverSizesFor(X_BasePellets.size(), physics);
  PhysicsOptions few_contacts = physics;
  few_contacts.contacts_per_pellet = 1;
  const internal::SolverSizes compile_sizes =
      internal::SolverSizesFor(X_BasePellets.size(), few_contacts);
  w.model = internal::LoadMjcfText(
      internal::BuildCellMjcf(config, X_BasePellets, physics, ArmModel::DefaultModelPath(),
                              compile_sizes, w.targets),
      "cell");
  w.model->nconmax = static_cast<int>(sizes.contacts);
  w.model->njmax = static_cast<int>(sizes.rows);
  w.model->nstack = static_cast<int>(sizes.stack);
  w.data.reset(mj_makeData(w.model.get()));
  if (!w.data) throw Error("twin: MuJoCo could not allocate the cell's simulation data");
  mjModel* m = w.model.get();
  auto need = [&](int type, const std::string& name) {
    const int id = mj_name2id(m, type, name.c_str());
    if (id < 0) throw Error("twin: the generated cell model has no '" + name + "'");
    return id;
  };
  w.check_every = std::max(1, static_cast<int>(std::lround(0.01 / physics.timestep_s)));
  for (std::size_t i = 0; i < X_BasePellets.size(); ++i) {
    const std::string name = PelletName(static_cast<int>(i));
    Impl::Pellet p;
    p.body = need(mjOBJ_BODY, name);
    p.geom = need(mjOBJ_GEOM, name);
    const int joint = need(mjOBJ_JOINT, name);
    p.qpos = m->jnt_qposadr[joint];
    p.dof = m->jnt_dofadr[joint];
    p.weld = need(mjOBJ_EQUALITY, SuctionWeldName(static_cast<int>(i)));
    p.mass = m->body_mass[p.body];
    std::copy_n(m->body_inertia + 3 * p.body, 3, p.inertia.begin());
    std::copy_n(m->body_invweight0 + 2 * p.body, 2, p.body_invweight.begin());
    std::copy_n(m->dof_invweight0 + p.dof, 6, p.dof_invweight.begin());
    w.pellets.push_back(p);
  }
  w.flange_body = need(mjOBJ_BODY, "flange");
  w.tcp_body = need(mjOBJ_BODY, kTcpBody);
  w.cup_geom = need(mjOBJ_GEOM, kCupGeom);
  for (int i = 0; i < hw::kNumJoints; ++i) {
    const int joint = need(mjOBJ_JOINT, "A" + std::to_string(i + 1));
    w.arm_qpos[static_cast<std::size_t>(i)] = m->jnt_qposadr[joint];
    w.arm_dof[static_cast<std::size_t>(i)] = m->jnt_dofadr[joint];
  }
  w.is_robot_geom.assign(static_cast<std::size_t>(m->ngeom), false);
  w.is_fixed_geom.assign(static_cast<std::size_t>(m->ngeom), false);
  for (int g = 0; g < m->ngeom; ++g) {
    if (m->geom_contype[g] == kRobotBit) {
      w.is_robot_geom[static_cast<std::size_t>(g)] = true;
      w.robot_geoms.push_back(g);
    }
    if (m->geom_contype[g] == kFixedBit || m->geom_contype[g] == kBoatSheetBit ||
        m->geom_contype[g] == kBoatProxyBit)
      w.is_fixed_geom[static_cast<std::size_t>(g)] = true;
  }
  w.arm_q = config.robot.home;
  w.PutArm(w.arm_q, hw::Joints::Zero());
  mj_forward(m, w.data.get());
  // MuJoCo scales its solver's stopping test by the model's mean inertia. The arm's inertia (and
  // its armature) dwarfs the pellets', and would stop the solver long before the pellets'
  // contacts converge: scale by the pellets alone, whose contacts are what the solver solves.
  if (!w.pellets.empty()) {
    double sum = 0.0;
    for (const Impl::Pellet& p : w.pellets) {
      for (int j = 0; j < 6; ++j) sum += w.data->qM[m->dof_Madr[p.dof + j]];
    }
    m->stat.meaninertia = sum / (6.0 * static_cast<double>(w.pellets.size()));
  }
}

CellWorld::~CellWorld() = default;
CellWorld::CellWorld(CellWorld&&) noexcept = default;

std::mutex& CellWorld::Mutex() const { return impl_->mutex; }

bool TouchesFixedCell(const Collision& c) { return c.other_geom.rfind("pellet_", 0) != 0; }

std::string TakeCollisions(CellWorld& world, std::vector<Collision>& log, std::mutex& log_mutex) {
  const std::vector<Collision> touched = world.TakeCollisions();
  if (touched.empty()) return {};
  std::string fixed;
  std::lock_guard lock(log_mutex);
  for (const Collision& c : touched) {
    log.push_back(c);
    if (fixed.empty() && TouchesFixedCell(c)) fixed = Describe(c);
  }
  return fixed;
}

std::string Describe(const Collision& c) {
  char text[200];
  std::snprintf(text, sizeof text, "collision at %.3f s: %s touched %s (%.2f mm deep)", c.time_s,
                c.robot_geom.c_str(), c.other_geom.c_str(), c.penetration_m * 1e3);
  return text;
}
CellWorld& CellWorld::operator=(CellWorld&&) noexcept = default;

CellWorld CellWorld::DropPile(const hw::CellConfig& config, const PileOptions& options,
                              PhysicsOptions physics) {
  if (options.pellets < 1 || options.pellets > kMaxPellets) {
    throw Error("pile: pellets must be 1 to " + std::to_string(kMaxPellets) + ", got " +
                std::to_string(options.pellets));
  }
  if (!(physics.timestep_s > 0.0) || !(options.settle_speed_mps > 0.0)) {
    throw Error("pile: the time step and the settle speed must be positive");
  }
  if (options.layers < 1 || options.layers > 3) {
    throw Error("pile: layers must be 1 to 3, got " + std::to_string(options.layers));
  }
  const hw::BoatConfig& boat = config.boat;
  // Spawn cells: a grid over the interior with room for a pellet in any orientation, kept a
  // margin from the walls so that a pellet landing on the pile's edge does not hop over one.
  const double cell = 2.0 * PelletHalfDiagonal(config.pellet) + 0.003;
  const double margin = 0.5 * cell;
  const int nx = static_cast<int>(std::floor((boat.interior_length_m - 2 * margin) / cell));
  const int ny = static_cast<int>(std::floor((boat.interior_width_m - 2 * margin) / cell));
  if (nx < 1 || ny < 1) throw Error("pile: the boat interior is too small for a pellet");
  const double x0 = -0.5 * (nx - 1) * cell;
  const double y0 = -0.5 * (ny - 1) * cell;

  // Spawn poses: `layers` levels of randomly chosen cells (more levels if the pellets do not fit),
  // each pellet turned at random, all falling at once; a level lands as a layer when there are
  // enough pellets to cover the floor.
  const int n = options.pellets;
  const int per_level_capacity = nx * ny;
  const int levels = std::max(options.layers, (n + per_level_capacity - 1) / per_level_capacity);
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double slack = 0.25 * (cell - 2 * PelletHalfDiagonal(config.pellet));
  std::uniform_real_distribution<double> jitter(-slack, slack);
  std::vector<hw::Pose> spawn;
  std::vector<int> cells(static_cast<std::size_t>(per_level_capacity));
  for (int level = 0; level < levels; ++level) {
    const int count = n / levels + (level < n % levels ? 1 : 0);
    std::iota(cells.begin(), cells.end(), 0);
    std::shuffle(cells.begin(), cells.end(), rng);
    for (int k = 0; k < count; ++k) {
      const int c = cells[static_cast<std::size_t>(k)];
      // One draw per statement: the order of arguments' evaluation is unspecified in C++.
      const double dx = jitter(rng);
      const double dy = jitter(rng);
      std::array<double, 4> wxyz{};
      for (double& v : wxyz) v = gauss(rng);
      const Eigen::Vector3d p_Boat(x0 + cell * (c % nx) + dx, y0 + cell * (c / nx) + dy,
                                   cell * (0.5 + level) + 0.002);
      const Eigen::Quaterniond q =
          Eigen::Quaterniond(wxyz[0], wxyz[1], wxyz[2], wxyz[3]).normalized();
      spawn.push_back(boat.X_BaseBoat * hw::MakePose(p_Boat, q.toRotationMatrix()));
    }
  }
  CellWorld world(config, spawn, physics);
  Impl& w = *world.impl_;

  // Fall and settle: until every pellet's centre has stayed slower than the settle speed for
  // 0.3 s (checked every 10 ms), or is asleep. Spin is not counted: MuJoCo's soft contacts leave
  // some settled pellets turning by about a degree per second, which would never pass.
  int calm_checks = 0;
  constexpr int kCalmChecks = 30;  // 0.3 s: a pellet tipping off another starts slowly
  const hw::Joints still = w.arm_q;
  // The pile settles awake; then it sleeps. (Pellets put to sleep one by one while the rest
  // still settle were measured to keep the pile from settling: the ones that stay awake among
  // sleeping neighbours creep at about 1 mm/s and keep waking them.)
  w.physics.sleep = false;
  for (int steps = 1; world.Time() < options.max_settle_time_s; ++steps) {
    w.StepOnce(still);
    if (steps % w.check_every != 0) continue;
    double fastest = world.MaxPelletSpeed();
    if (options.progress && steps % (10 * w.check_every) == 0)
      options.progress(world.Time(), fastest);
    calm_checks = fastest < options.settle_speed_mps ? calm_checks + 1 : 0;
    if (calm_checks >= kCalmChecks) {
      w.settled = true;
      break;
    }
  }
  w.physics.sleep = physics.sleep;
  mj_forward(w.model.get(), w.data.get());
  w.settle_penetration_m = world.MaxPenetration();
  if (w.settled && physics.sleep) {
    for (Impl::Pellet& p : w.pellets) w.Sleep(p);
  }
  mj_forward(w.model.get(), w.data.get());  // positions and contacts of the final state
  w.settle_time_s = world.Time();
  const SimulationHealth health = world.Health();
  if (health.warnings > 0) {
    throw Error("pile: MuJoCo ran out of buffers (" + std::to_string(health.max_contacts) + " of " +
                std::to_string(health.contact_capacity) + " contacts, " +
                std::to_string(health.max_constraint_rows) + " of " +
                std::to_string(health.constraint_rows_capacity) +
                " constraint rows): raise PhysicsOptions::contacts_per_pellet");
  }
  return world;
}

void CellWorld::Step(double seconds) {
  const int steps = static_cast<int>(std::llround(seconds / impl_->model->opt.timestep));
  const hw::Joints still = impl_->arm_q;
  for (int i = 0; i < steps; ++i) impl_->StepOnce(still);
  // mj_step leaves positions and contacts at the state before its integration: bring them level
  // with the velocities.
  mj_forward(impl_->model.get(), impl_->data.get());
}

void CellWorld::MoveArm(const hw::Joints& q, double seconds) {
  if (!q.allFinite()) throw Error("twin: MoveArm: the joint target holds a NaN or infinity");
  Impl& w = *impl_;
  const int steps = std::max(1, static_cast<int>(std::llround(seconds / w.model->opt.timestep)));
  const hw::Joints start = w.arm_q;
  for (int i = 1; i <= steps; ++i) w.StepOnce(start + (q - start) * (double(i) / steps));
  mj_forward(w.model.get(), w.data.get());
}

void CellWorld::SetArmJoints(const hw::Joints& q) {
  if (!q.allFinite()) throw Error("twin: SetArmJoints: the joints hold a NaN or infinity");
  impl_->arm_q = q;
  impl_->PutArm(q, hw::Joints::Zero());
  mj_forward(impl_->model.get(), impl_->data.get());
}

hw::Joints CellWorld::ArmJoints() const { return impl_->arm_q; }

hw::Pose CellWorld::FlangePose() const {
  const mjData* d = impl_->data.get();
  const int b = impl_->flange_body;
  return PoseFrom(d->xpos + 3 * b, d->xmat + 9 * b);
}

hw::Pose CellWorld::TcpPose() const {
  const mjData* d = impl_->data.get();
  const int b = impl_->tcp_body;
  return PoseFrom(d->xpos + 3 * b, d->xmat + 9 * b);
}

std::vector<Collision> CellWorld::TakeCollisions() { return std::exchange(impl_->collisions, {}); }

void CellWorld::SetSuction(bool on) {
  impl_->suction_on = on;
  if (!on) impl_->Release("released");
}

bool CellWorld::SuctionOn() const { return impl_->suction_on; }
bool CellWorld::Vacuum() const { return impl_->held >= 0; }
int CellWorld::HeldPellet() const { return impl_->held; }

std::vector<SuctionEvent> CellWorld::TakeSuctionEvents() {
  return std::exchange(impl_->suction_events, {});
}

void CellWorld::PushPellet(int id, const Eigen::Vector3d& velocity_mps) {
  Impl& w = *impl_;
  if (id < 0 || id >= PelletCount()) throw Error("twin: no pellet " + std::to_string(id));
  if (!velocity_mps.allFinite()) throw Error("twin: a pellet's push must be finite");
  Impl::Pellet& p = w.pellets[static_cast<std::size_t>(id)];
  if (p.retired || id == w.held) return;
  if (p.asleep) w.Wake(p);
  for (int j = 0; j < 3; ++j) w.data->qvel[p.dof + j] = velocity_mps[j];
}

void CellWorld::PlacePellet(int id, const hw::Pose& X_BasePellet) {
  Impl& w = *impl_;
  if (id < 0 || id >= PelletCount()) throw Error("twin: no pellet " + std::to_string(id));
  if (!X_BasePellet.matrix().allFinite()) throw Error("twin: a pellet's pose must be finite");
  Impl::Pellet& p = w.pellets[static_cast<std::size_t>(id)];
  if (p.retired || id == w.held) throw Error("twin: pellet " + std::to_string(id) + " is not free");
  if (p.asleep) w.Wake(p);
  mjtNum* q = w.data->qpos + p.qpos;
  for (int j = 0; j < 3; ++j) q[j] = X_BasePellet.translation()[j];
  const Eigen::Quaterniond r(X_BasePellet.linear());
  q[3] = r.w();
  q[4] = r.x();
  q[5] = r.y();
  q[6] = r.z();
  std::fill_n(w.data->qvel + p.dof, 6, 0.0);
  mj_forward(w.model.get(), w.data.get());
}

void CellWorld::SlipHeldPellet(const Eigen::Vector2d& shift_m) {
  Impl& w = *impl_;
  if (w.held < 0) throw Error("twin: no pellet on the cup to slip");
  if (!shift_m.allFinite()) throw Error("twin: a slip must be finite");
  Impl::Pellet& p = w.pellets[static_cast<std::size_t>(w.held)];
  // The weld's pellet position in the TCP frame, and the pellet itself with it: the weld then
  // holds it where it slipped to, with no jolt that would tear the seal.
  mjtNum* eq = w.model->eq_data + mjNEQDATA * p.weld;
  eq[3] += shift_m.x();
  eq[4] += shift_m.y();
  const mjData* d = w.data.get();
  const hw::Pose X_BaseTcp = internal::PoseFrom(d->xpos + 3 * w.tcp_body, d->xmat + 9 * w.tcp_body);
  const Eigen::Vector3d moved = X_BaseTcp.linear() * Eigen::Vector3d(shift_m.x(), shift_m.y(), 0);
  for (int j = 0; j < 3; ++j) w.data->qpos[p.qpos + j] += moved[j];
  mj_forward(w.model.get(), w.data.get());
}

int CellWorld::AsleepCount() const {
  return static_cast<int>(std::count_if(impl_->pellets.begin(), impl_->pellets.end(),
                                        [](const Impl::Pellet& p) { return p.asleep; }));
}

SimulationHealth CellWorld::Health() const {
  const mjData* d = impl_->data.get();
  SimulationHealth h;
  for (int i = 0; i < mjNWARNING; ++i) h.warnings += d->warning[i].number;
  h.max_contacts = d->maxuse_con;
  h.contact_capacity = impl_->model->nconmax;
  h.max_constraint_rows = d->maxuse_efc;
  h.constraint_rows_capacity = impl_->model->njmax;
  h.max_stack_use = d->maxuse_stack;
  h.stack_capacity = impl_->model->nstack;
  return h;
}

bool CellWorld::Settled() const { return impl_->settled; }

double CellWorld::Time() const { return impl_->data->time; }

int CellWorld::PelletCount() const { return static_cast<int>(impl_->pellets.size()); }

hw::Pose CellWorld::PelletPose(int id) const {
  if (id < 0 || id >= PelletCount()) {
    throw Error("twin: no pellet " + std::to_string(id) + " (there are " +
                std::to_string(PelletCount()) + ")");
  }
  const int b = impl_->pellets[static_cast<std::size_t>(id)].body;
  return PoseFrom(impl_->data->xpos + 3 * b, impl_->data->xmat + 9 * b);
}

double CellWorld::MaxPelletSpeed() const {
  double fastest = 0.0;
  for (const Impl::Pellet& p : impl_->pellets) fastest = std::max(fastest, impl_->Speed(p));
  return fastest;
}

double CellWorld::MaxPenetration() const {
  double deepest = 0.0;
  for (int i = 0; i < impl_->data->ncon; ++i)
    deepest = std::max(deepest, -impl_->data->contact[i].dist);
  return deepest;
}

std::string CellWorld::Mjcf() const {
  std::vector<hw::Pose> poses;
  for (int i = 0; i < PelletCount(); ++i) poses.push_back(PelletPose(i));
  return BuildCellMjcf(impl_->config, poses, impl_->physics, ArmModel::DefaultModelPath(),
                       impl_->targets);
}

const mjModel* internal::WorldAccess::Model(const CellWorld& world) {
  return world.impl_->model.get();
}
const mjData* internal::WorldAccess::Data(const CellWorld& world) {
  return world.impl_->data.get();
}

double CellWorld::SettleTime() const { return impl_->settle_time_s; }
double CellWorld::SettlePenetration() const { return impl_->settle_penetration_m; }

}  // namespace binpick::twin

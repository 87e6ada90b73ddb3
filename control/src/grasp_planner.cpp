#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Geometry>
#include <btBulletCollisionCommon.h>

#include <binpick/control/grasp_planner.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/tool.hpp>

namespace binpick::control {

namespace {

constexpr int kFixedGroup = 1;           // boat, tube
constexpr int kSceneGroup = 2;           // what the scan saw
constexpr double kShapeMargin = 0.0001;  // m: Bullet's own rounding, inside every shape

btTransform ToBullet(const hw::Pose& X) {
  const Eigen::Matrix3d& R = X.linear();
  const Eigen::Vector3d& p = X.translation();
  return btTransform(
      btMatrix3x3(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)),
      btVector3(p.x(), p.y(), p.z()));
}

std::unique_ptr<btConvexInternalShape> MakeShape(hw::ToolSolid::Kind kind,
                                                 const Eigen::Vector3d& half, double inflate) {
  const btVector3 h(half.x() + inflate, half.y() + inflate, half.z() + inflate);
  std::unique_ptr<btConvexInternalShape> shape;
  if (kind == hw::ToolSolid::Kind::kCylinder) {
    shape = std::make_unique<btCylinderShapeZ>(h);
  } else {
    shape = std::make_unique<btBoxShape>(h);
  }
  shape->setMargin(kShapeMargin);
  return shape;
}

// The first thing a query object touches (penetration), with the scene cells a grasp may
// touch (its own pellet's) left out.
struct FirstContact : btCollisionWorld::ContactResultCallback {
  const std::vector<char>* excluded = nullptr;
  const btCollisionObject* hit = nullptr;
  btScalar addSingleResult(btManifoldPoint& cp, const btCollisionObjectWrapper* a, int, int,
                           const btCollisionObjectWrapper* b, int, int) override {
    if (cp.getDistance() >= 0) return 0;
    const btCollisionObject* other = b->getCollisionObject();
    if (other->getUserIndex() < 0) other = a->getCollisionObject();
    const int cell = other->getUserIndex2();
    if (cell >= 0 && excluded && (*excluded)[static_cast<std::size_t>(cell)]) return 0;
    if (!hit) hit = other;
    return 0;
  }
};

}  // namespace

struct GraspPlanner::Impl {
  hw::CellConfig cfg;
  GraspOptions options;
  hw::Kr5Kinematics kin;
  std::vector<hw::ToolSolid> solids;

  btDefaultCollisionConfiguration configuration;
  btCollisionDispatcher dispatcher{&configuration};
  btDbvtBroadphase broadphase;
  btCollisionWorld world{&dispatcher, &broadphase, &configuration};

  struct Object {
    std::unique_ptr<btCollisionShape> shape;
    std::unique_ptr<btCollisionObject> object;
    std::string name;
  };
  std::vector<Object> fixed;
  std::vector<Object> cells;  // the scanned scene, one column per occupied grid cell
  std::vector<Eigen::Vector3d> cell_tops_Base;  // the top centre of each column
  std::vector<char> removed;                    // columns of pellets picked since the scan
  std::optional<hw::Pose> tube_view;            // where the tool goes after a pick
  btCollisionObject* tube_object = nullptr;

  // The tool's solids as query objects: against the fixed cell and against the scene (the cup
  // with its own, smaller clearance), and the held pellet.
  struct Query {
    std::unique_ptr<btCollisionShape> shape;
    btCollisionObject object;
    hw::Pose X_FlangeSolid;
    std::string name;
  };
  std::vector<std::unique_ptr<Query>> tool_vs_fixed;
  std::vector<std::unique_ptr<Query>> tool_vs_scene;
  std::unique_ptr<Query> pellet_vs_fixed;
  std::unique_ptr<Query> pellet_vs_scene;

  Impl(const hw::CellConfig& c, GraspOptions o)
      : cfg(c), options(o), kin(c.calibration.X_FlangeTcp), solids(hw::ToolSolids(c)) {
    AddFixed();
    for (const hw::ToolSolid& s : solids) {
      // The cup, at the bottom of the boat beside a wall, keeps half the clearance.
      const double wall =
          s.name == "tool_cup" ? 0.5 * options.wall_clearance_m : options.wall_clearance_m;
      tool_vs_fixed.push_back(MakeQuery(s.kind, s.half_extents_m, wall, s.X_FlangeSolid, s.name));
      const double inflate =
          s.name == "tool_cup" ? options.cup_clearance_m : options.scene_clearance_m;
      tool_vs_scene.push_back(
          MakeQuery(s.kind, s.half_extents_m, inflate, s.X_FlangeSolid, s.name));
    }
    // The arm's wrist behind the flange (the KR 5's links 5 and 6: a capsule of 50 mm radius
    // about the wrist centre, 105 mm behind the flange, turning with A5): a sphere holding both,
    // against the fixed cell only.
    {
      auto q = std::make_unique<Query>();
      q->shape = std::make_unique<btSphereShape>(0.105 + options.wall_clearance_m);
      q->shape->setMargin(kShapeMargin);
      q->object.setCollisionShape(q->shape.get());
      q->object.setUserIndex(-1);
      q->object.setUserIndex2(-1);
      q->X_FlangeSolid = hw::MakePose(Eigen::Vector3d(0, 0, -0.105));
      q->name = "the arm's wrist";
      tool_vs_fixed.push_back(std::move(q));
    }
    const Eigen::Vector3d pellet(cfg.pellet.diameter_m / 2, cfg.pellet.diameter_m / 2,
                                 cfg.pellet.length_m / 2);
    // The held pellet leaves the floor it lay on, and may graze a wall it lay against as it is
    // lifted along it: against the fixed cell it is shrunk a little too.
    pellet_vs_fixed = MakeQuery(hw::ToolSolid::Kind::kCylinder, pellet, -0.0003,
                                hw::Pose::Identity(), "the held pellet");
    // Against the scene the held pellet is shrunk a little: it starts out touching the pellets
    // it lay on.
    pellet_vs_scene = MakeQuery(hw::ToolSolid::Kind::kCylinder, pellet, -0.0005,
                                hw::Pose::Identity(), "the held pellet");
  }

  ~Impl() {
    for (Object& o : cells) world.removeCollisionObject(o.object.get());
    for (Object& o : fixed) world.removeCollisionObject(o.object.get());
  }

  std::unique_ptr<Query> MakeQuery(hw::ToolSolid::Kind kind, const Eigen::Vector3d& half,
                                   double inflate, const hw::Pose& X, const std::string& name) {
    auto q = std::make_unique<Query>();
    q->shape = MakeShape(kind, half, inflate);
    q->object.setCollisionShape(q->shape.get());
    q->object.setUserIndex(-1);
    q->object.setUserIndex2(-1);
    q->X_FlangeSolid = X;
    q->name = name;
    return q;
  }

  void AddObject(std::vector<Object>& into, std::unique_ptr<btCollisionShape> shape,
                 const hw::Pose& X, std::string name, int group, int cell) {
    Object o;
    o.shape = std::move(shape);
    o.shape->setMargin(kShapeMargin);
    o.object = std::make_unique<btCollisionObject>();
    o.object->setCollisionShape(o.shape.get());
    o.object->setWorldTransform(ToBullet(X));
    o.object->setUserIndex(group);
    o.object->setUserIndex2(cell);
    o.name = std::move(name);
    world.addCollisionObject(o.object.get(), group, kFixedGroup | kSceneGroup);
    into.push_back(std::move(o));
  }

  void AddFixed() {
    const hw::BoatConfig& b = cfg.boat;
    const double L = b.interior_length_m;
    const double W = b.interior_width_m;
    const double H = b.wall_height_m;
    const double t = b.wall_thickness_m;
    auto box = [&](const Eigen::Vector3d& centre, const Eigen::Vector3d& half, const char* name) {
      AddObject(fixed, std::make_unique<btBoxShape>(btVector3(half.x(), half.y(), half.z())),
                b.X_BaseBoat * hw::MakePose(centre), name, kFixedGroup, -1);
    };
    box({0, 0, -t / 2}, {L / 2 + t, W / 2 + t, t / 2}, "the boat's floor");
    // What the boat stands on: nothing goes below its floor's level within 30 cm of it.
    box({0, 0, -t - 0.02}, {L / 2 + 0.3, W / 2 + 0.3, 0.02}, "the boat's table");
    box({L / 2 + t / 2, 0, H / 2}, {t / 2, W / 2 + t, H / 2}, "the boat's +x wall");
    box({-L / 2 - t / 2, 0, H / 2}, {t / 2, W / 2 + t, H / 2}, "the boat's -x wall");
    box({0, W / 2 + t / 2, H / 2}, {L / 2 + t, t / 2, H / 2}, "the boat's +y wall");
    box({0, -W / 2 - t / 2, H / 2}, {L / 2 + t, t / 2, H / 2}, "the boat's -y wall");
    // The tube as a solid post whose top is the mouth (the wall is 3 mm).
    const hw::TubeConfig& tube = cfg.tube;
    const double r = tube.inner_diameter_m / 2 + 0.003;
    AddObject(fixed, std::make_unique<btCylinderShapeZ>(btVector3(r, r, tube.length_m / 2)),
              tube.X_BaseTube * hw::MakePose(Eigen::Vector3d(0, 0, -tube.length_m / 2)), "the tube",
              kFixedGroup, -1);
    tube_object = fixed.back().object.get();
  }

  void SetScene(const perception::Cloud& cloud) {
    for (Object& o : cells) world.removeCollisionObject(o.object.get());
    cells.clear();
    cell_tops_Base.clear();
    const hw::BoatConfig& b = cfg.boat;
    const double c = options.scene_cell_m;
    const int nx = static_cast<int>(std::ceil(b.interior_length_m / c));
    const int ny = static_cast<int>(std::ceil(b.interior_width_m / c));
    std::vector<float> top(static_cast<std::size_t>(nx * ny), -1.0f);
    const hw::Pose X_BoatBase = b.X_BaseBoat.inverse();
    for (const Eigen::Vector3f& pf : cloud.points_m) {
      const Eigen::Vector3d p = X_BoatBase * pf.cast<double>();
      const int ix = static_cast<int>(std::floor((p.x() + b.interior_length_m / 2) / c));
      const int iy = static_cast<int>(std::floor((p.y() + b.interior_width_m / 2) / c));
      if (ix < 0 || iy < 0 || ix >= nx || iy >= ny || !(p.z() < b.wall_height_m + 0.05)) continue;
      float& t = top[static_cast<std::size_t>(iy * nx + ix)];
      t = std::max(t, static_cast<float>(p.z()));
    }
    const double floor_noise = 0.001;
    for (int iy = 0; iy < ny; ++iy) {
      for (int ix = 0; ix < nx; ++ix) {
        const double h = top[static_cast<std::size_t>(iy * nx + ix)];
        if (h <= floor_noise) continue;
        const double x = -b.interior_length_m / 2 + (ix + 0.5) * c;
        const double y = -b.interior_width_m / 2 + (iy + 0.5) * c;
        const int index = static_cast<int>(cells.size());
        AddObject(cells, std::make_unique<btBoxShape>(btVector3(c / 2, c / 2, h / 2)),
                  b.X_BaseBoat * hw::MakePose(Eigen::Vector3d(x, y, h / 2)), "a scanned surface",
                  kSceneGroup, index);
        cell_tops_Base.push_back(b.X_BaseBoat * Eigen::Vector3d(x, y, h));
      }
    }
    removed.assign(cells.size(), 0);
  }

  // The columns whose top lies in the pellet's volume, grown by `grow`.
  std::vector<char> CellsOf(const perception::Detection& d, double grow) const {
    std::vector<char> in(cells.size(), 0);
    const double r = cfg.pellet.diameter_m / 2 + grow;
    const double h = cfg.pellet.length_m / 2 + grow;
    for (std::size_t i = 0; i < cell_tops_Base.size(); ++i) {
      const Eigen::Vector3d v = cell_tops_Base[i] - d.centre_Base;
      const double along = v.dot(d.axis_Base);
      const double across = (v - along * d.axis_Base).norm();
      if (std::abs(along) <= h && across <= r) in[i] = 1;
    }
    return in;
  }

  void Remove(const perception::Detection& d) {
    const std::vector<char> in = CellsOf(d, 0.0015);
    for (std::size_t i = 0; i < in.size(); ++i) {
      if (in[i]) removed[i] = 1;
    }
  }

  const btCollisionObject* Test(Query& q, const hw::Pose& X_BaseFlange, int mask,
                                const std::vector<char>* excluded) {
    q.object.setWorldTransform(ToBullet(X_BaseFlange * q.X_FlangeSolid));
    FirstContact result;
    result.m_collisionFilterGroup = 0xffff;
    result.m_collisionFilterMask = mask;
    result.excluded = excluded;
    world.contactTest(&q.object, result);
    return result.hit;
  }

  std::string NameOf(const btCollisionObject* o) const {
    const int cell = o->getUserIndex2();
    if (cell >= 0) {
      const Eigen::Vector3d p = cell_tops_Base[static_cast<std::size_t>(cell)] * 1e3;
      char text[96];
      std::snprintf(text, sizeof text, "a scanned surface at X %.0f Y %.0f Z %.0f mm", p.x(), p.y(),
                    p.z());
      return text;
    }
    for (const Object& f : fixed) {
      if (f.object.get() == o) return f.name;
    }
    return "something";
  }

  // Why the tool (and a held pellet) at X_BaseTcp collides, or nullopt.
  std::optional<std::string> Collides(const hw::Pose& X_BaseTcp, const hw::Pose* X_TcpPellet,
                                      const std::vector<char>* excluded, bool scene,
                                      bool pellet_vs_scene_too) {
    const hw::Pose X_BaseFlange = X_BaseTcp * cfg.calibration.X_FlangeTcp.inverse();
    for (auto& q : tool_vs_fixed) {
      if (const btCollisionObject* hit = Test(*q, X_BaseFlange, kFixedGroup, nullptr))
        return q->name + " would touch " + NameOf(hit);
    }
    if (scene) {
      for (auto& q : tool_vs_scene) {
        if (const btCollisionObject* hit = Test(*q, X_BaseFlange, kSceneGroup, excluded))
          return q->name + " would touch " + NameOf(hit);
      }
    }
    if (X_TcpPellet) {
      const hw::Pose X = cfg.calibration.X_FlangeTcp * *X_TcpPellet;
      pellet_vs_fixed->X_FlangeSolid = X;
      if (const btCollisionObject* hit = Test(*pellet_vs_fixed, X_BaseFlange, kFixedGroup, nullptr))
        return "the held pellet would touch " + NameOf(hit);
      if (scene && pellet_vs_scene_too) {
        pellet_vs_scene->X_FlangeSolid = X;
        if (const btCollisionObject* hit =
                Test(*pellet_vs_scene, X_BaseFlange, kSceneGroup, excluded))
          return "the held pellet would touch " + NameOf(hit);
      }
    }
    return std::nullopt;
  }

  // What a PTP from q_from to q_to (joint interpolation, as the robot moves) would touch of the
  // fixed cell, with the held pellet if any; sampled so that no point of the tool, within a metre
  // of the base's axes, moves more than 4 mm between samples (a thin tube is not skipped).
  std::optional<std::string> PtpCollides(const hw::Joints& q_from, const hw::Joints& q_to,
                                         const hw::Pose* X_TcpPellet,
                                         const std::vector<char>* excluded = nullptr) {
    const double largest = (q_to - q_from).cwiseAbs().maxCoeff();
    const int n = std::max(4, static_cast<int>(std::ceil(largest * 1.0 / 0.004)));
    for (int k = 1; k <= n; ++k) {
      const hw::Joints q = q_from + (q_to - q_from) * (static_cast<double>(k) / n);
      // Against the scene too when one is given (the moves over the boat).
      if (std::optional<std::string> hit = Collides(kin.Forward(q), X_TcpPellet, excluded,
                                                    excluded != nullptr, excluded != nullptr))
        return hit;
    }
    return std::nullopt;
  }

  // The inverse solution nearest q_near inside the envelope, or why not.
  std::optional<hw::Joints> Reach(const hw::Pose& X, const hw::Joints& q_near,
                                  std::string* why) const {
    const std::string v = cfg.safety.Violation(X.translation());
    if (!v.empty()) {
      *why = "outside the safety envelope: " + v;
      return std::nullopt;
    }
    const hw::IkResult ik = kin.Inverse(X, q_near);
    if (!ik.Reachable() || !ik.nearest) {
      *why = "unreachable: " + ik.reason;
      return std::nullopt;
    }
    return ik.solutions[*ik.nearest].q;
  }

  // A straight line the arm can follow: inverse solutions along it that stay on one branch.
  std::optional<hw::Joints> ReachLine(const hw::Pose& from, const hw::Pose& to,
                                      const hw::Joints& q_from, std::string* why) const {
    hw::Joints q = q_from;
    constexpr int kSteps = 5;
    for (int k = 1; k <= kSteps; ++k) {
      const double s = static_cast<double>(k) / kSteps;
      hw::Pose X = to;
      X.translation() = from.translation() + s * (to.translation() - from.translation());
      const std::optional<hw::Joints> next = Reach(X, q, why);
      if (!next) return std::nullopt;
      if ((*next - q).cwiseAbs().maxCoeff() > hw::DegToRad(30.0)) {
        *why = "the straight line passes near a singularity (an axis would turn over 30 deg)";
        return std::nullopt;
      }
      q = *next;
    }
    return q;
  }
};

GraspPlanner::GraspPlanner(const hw::CellConfig& config, GraspOptions options)
    : impl_(std::make_unique<Impl>(config, options)) {}

GraspPlanner::~GraspPlanner() = default;

void GraspPlanner::SetScene(const perception::Cloud& cloud) { impl_->SetScene(cloud); }

void GraspPlanner::SetTubeMouth(const Eigen::Vector3d& mouth_Base) {
  hw::Pose X = impl_->cfg.tube.X_BaseTube;
  X.translation() = mouth_Base;
  impl_->tube_object->setWorldTransform(
      ToBullet(X * hw::MakePose(Eigen::Vector3d(0, 0, -impl_->cfg.tube.length_m / 2))));
  impl_->world.updateSingleAabb(impl_->tube_object);
}

void GraspPlanner::SetTubeView(const hw::Pose& X_BaseTcp) { impl_->tube_view = X_BaseTcp; }

void GraspPlanner::RemoveFromScene(const perception::Detection& detection) {
  impl_->Remove(detection);
}

const hw::Kr5Kinematics& GraspPlanner::Kinematics() const { return impl_->kin; }

std::optional<std::string> GraspPlanner::Collides(const hw::Pose& X_BaseTcp,
                                                  const hw::Pose* X_TcpPellet) const {
  return impl_->Collides(X_BaseTcp, X_TcpPellet, &impl_->removed, true, true);
}

Result<GraspPlan, GraspRejection> GraspPlanner::PlanGrasp(const perception::Detection& d,
                                                          const hw::Joints& q_now) const {
  Impl& m = *impl_;
  const GraspOptions& o = m.options;
  GraspRejection rejection;
  // The columns the cup may touch: this pellet's, and those of pellets picked since the scan.
  std::vector<char> excluded = m.CellsOf(d, 0.0015);
  for (std::size_t i = 0; i < excluded.size(); ++i) excluded[i] |= m.removed[i];

  const Eigen::Vector3d n = d.approach_Base.normalized();  // out of the surface
  const Eigen::Matrix3d R_home = m.cfg.robot.X_BaseTcp_camera_home.linear();
  // Lean directions for a tilt: away from the nearest wall first, then the boat's axes.
  const hw::Pose X_BoatBase = m.cfg.boat.X_BaseBoat.inverse();
  const Eigen::Vector3d g_Boat = X_BoatBase * d.grasp_Base;
  const double to_x = m.cfg.boat.interior_length_m / 2 - std::abs(g_Boat.x());
  const double to_y = m.cfg.boat.interior_width_m / 2 - std::abs(g_Boat.y());
  const Eigen::Matrix3d R_Boat = m.cfg.boat.X_BaseBoat.linear();
  const Eigen::Vector3d away_x = R_Boat * Eigen::Vector3d(g_Boat.x() > 0 ? -1 : 1, 0, 0);
  const Eigen::Vector3d away_y = R_Boat * Eigen::Vector3d(0, g_Boat.y() > 0 ? -1 : 1, 0);
  std::vector<Eigen::Vector3d> leans;
  if (to_x < to_y) {
    leans = {away_x, away_y, -away_y, (away_x + away_y).normalized(),
             (away_x - away_y).normalized()};
  } else {
    leans = {away_y, away_x, -away_x, (away_x + away_y).normalized(),
             (away_y - away_x).normalized()};
  }

  // The pellet in the TCP frame once held: the gripped face drawn flat against the cup's lip (the
  // bellows aligns it), where the cup touched it.
  const double r = m.cfg.pellet.diameter_m / 2;
  const double half = m.cfg.pellet.length_m / 2;
  const Eigen::Vector3d axis = d.axis_Base.normalized();
  const bool end_grip = std::abs(n.dot(axis)) > std::cos(hw::DegToRad(45.0));
  // Near a wall the cup moves off the end face's centre, away from the wall, as far as it stays
  // whole on the face (with half a millimetre to spare).
  Eigen::Vector3d grasp_point = d.grasp_Base;
  if (end_grip) {
    const double r_cup = m.cfg.gripper.cup_diameter_m / 2;
    const double slack = std::max(0.0, r - r_cup - 0.0005);
    const double near = r_cup + o.wall_clearance_m + slack;
    Eigen::Vector3d away = Eigen::Vector3d::Zero();
    if (to_x < near) away += away_x;
    if (to_y < near) away += away_y;
    away -= away.dot(n) * n;  // in the face
    if (away.norm() > 1e-6) grasp_point += slack * away.normalized();
  }
  auto held_pose = [&](const hw::Pose& X_BaseTcp_surface, const Eigen::Vector3d& point,
                       const Eigen::Vector3d& normal) {
    const Eigen::Matrix3d Rt = X_BaseTcp_surface.linear().transpose();
    if (std::abs(normal.dot(axis)) > std::cos(hw::DegToRad(45.0))) {  // an end face
      const Eigen::Vector3d face_centre =
          d.centre_Base + half * (normal.dot(axis) > 0 ? 1 : -1) * axis;
      const Eigen::Vector3d v = Rt * (face_centre - point);
      return hw::MakePose(Eigen::Vector3d(v.x(), v.y(), half), Eigen::Matrix3d::Identity());
    }
    Eigen::Vector3d a = Rt * axis;
    a.z() = 0;
    a = a.norm() > 1e-9 ? a.normalized() : Eigen::Vector3d::UnitX();
    const double along = (d.centre_Base - point).dot(axis);
    const Eigen::Matrix3d R =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), a).toRotationMatrix();
    return hw::MakePose(along * a + Eigen::Vector3d(0, 0, r), R);
  };

  // The approach (and the retreat) long enough that above the grasp the held pellet clears the
  // boat's walls before the arm moves sideways.
  const double wall_top_z =
      (m.cfg.boat.X_BaseBoat * Eigen::Vector3d(0, 0, m.cfg.boat.wall_height_m)).z();
  const double clear_z = wall_top_z + m.cfg.pellet.length_m + 0.02;
  // Where on the pellet: as detected, then (a side) further round the cylinder, square-on there
  // too, away from what is in the way.
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> surfaces{{grasp_point, n}};
  // A slanted pellet also by the surface it was not detected by: its upper end, or the side
  // facing up (its end may face a wall it leans on). The side first: on a side the cup centres
  // itself on the cylinder's crest, while on an end face it holds the pellet wherever it sealed,
  // and a slanted end's centre is the least certain of a detection (seed 5 of the clearing
  // table lost a pellet on the tube's rim, held 0.55 mm off the cup's axis).
  if (d.posture == perception::PelletPosture::kSlanted) {
    const Eigen::Vector3d a_up = axis.z() >= 0 ? axis : -axis;
    if (end_grip) {
      Eigen::Vector3d side_up = Eigen::Vector3d::UnitZ() - a_up.z() * a_up;
      if (side_up.norm() > 1e-6) {
        side_up.normalize();
        surfaces.insert(surfaces.begin(), {d.centre_Base + r * side_up, side_up});
      }
    } else {
      surfaces.emplace_back(d.centre_Base + half * a_up, a_up);
    }
  }
  if (o.end_face_first && !end_grip) {
    // Both ends of a lying pellet (the upper one of a slanted), before any side.
    const Eigen::Vector3d a_up = axis.z() >= 0 ? axis : -axis;
    std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> ends{
        {d.centre_Base + half * a_up, a_up}};
    if (d.posture == perception::PelletPosture::kLying)
      ends.emplace_back(d.centre_Base - half * a_up, -a_up);
    for (auto& e : surfaces)
      if (std::abs(e.second.dot(axis)) <= std::cos(hw::DegToRad(45.0))) ends.push_back(e);
    surfaces = std::move(ends);
  }
  if (!end_grip) {
    for (const double turn_deg : {15.0, -15.0, 30.0, -30.0}) {
      const Eigen::AngleAxisd turn(hw::DegToRad(turn_deg), axis);
      const Eigen::Vector3d on_axis =
          d.centre_Base + (grasp_point - d.centre_Base).dot(axis) * axis;
      const Eigen::Vector3d n2 = turn * n;
      surfaces.emplace_back(on_axis + r * n2, n2);
    }
  }
  for (const auto& [surface_point, surface_normal] : surfaces)
    for (double tilt = 0.0; tilt <= o.max_tilt_deg + 1e-9; tilt += o.tilt_step_deg) {
      const std::size_t lean_count = tilt == 0.0 ? 1 : leans.size();
      for (std::size_t li = 0; li < lean_count; ++li) {
        // The tool's axis (out of the cup, into the surface), leaning its rod towards `lean`.
        Eigen::Vector3d rod = surface_normal;  // from the tip up the rod
        if (tilt > 0) {
          Eigen::Vector3d lean = leans[li] - leans[li].dot(surface_normal) * surface_normal;
          if (lean.norm() < 1e-6) continue;
          lean.normalize();
          const double t = hw::DegToRad(tilt);
          rod = (std::cos(t) * surface_normal + std::sin(t) * lean).normalized();
        }
        const Eigen::Vector3d z = -rod;
        const Eigen::Matrix3d R0 =
            Eigen::Quaterniond::FromTwoVectors(R_home.col(2), z).toRotationMatrix() * R_home;
        for (int k = 0; k < o.yaw_steps; ++k) {
          // Yaws in the order 0, +1, -1, +2, ... steps: nearest the camera home's first.
          const int j = (k + 1) / 2 * (k % 2 == 1 ? 1 : -1);
          const double yaw = 360.0 / o.yaw_steps * j;
          const Eigen::Matrix3d R = Eigen::AngleAxisd(hw::DegToRad(yaw), z).toRotationMatrix() * R0;
          ++rejection.poses_checked;
          const hw::Pose X_surface = hw::MakePose(surface_point, R);
          hw::Pose X_grasp = X_surface;
          X_grasp.translation() += o.press_m * z;
          const double rise = std::max(0.05, -z.z());  // the tool's axis points down
          const double approach =
              std::max(m.cfg.robot.speeds.approach_m, (clear_z - X_grasp.translation().z()) / rise);
          hw::Pose X_above = X_grasp;
          X_above.translation() -= approach * z;
          std::string why;
          const std::optional<hw::Joints> q_above = m.Reach(X_above, q_now, &why);
          if (!q_above) {
            rejection.why = "above the grasp: " + why;
            continue;
          }
          const std::optional<hw::Joints> q_grasp = m.ReachLine(X_above, X_grasp, *q_above, &why);
          if (!q_grasp) {
            rejection.why = "descent: " + why;
            continue;
          }
          const hw::Pose X_TcpPellet = held_pose(X_surface, surface_point, surface_normal);
          std::optional<std::string> hit;
          // The descent and the retreat (the pellet on the cup from 2 mm up).
          for (double s = 0.0; s <= approach + 1e-9 && !hit; s += o.path_step_m) {
            hw::Pose X = X_grasp;
            X.translation() -= s * z;
            hit = m.Collides(X, s >= 0.002 ? &X_TcpPellet : nullptr, &excluded, true, true);
            if (hit) *hit = (s < 0.001 ? "at the grasp: " : "on the descent: ") + *hit;
          }
          // The PTP from where the arm is to above the grasp.
          if (!hit && (hit = m.PtpCollides(q_now, *q_above, nullptr, &excluded)))
            *hit = "on the way there: " + *hit;
          // With the pellet, from above the grasp to the tube's view.
          if (!hit && m.tube_view) {
            std::string w;
            const std::optional<hw::Joints> q_view = m.Reach(*m.tube_view, *q_above, &w);
            if (!q_view) {
              hit = "the tube's view from there: " + w;
            } else if ((hit = m.PtpCollides(*q_above, *q_view, &X_TcpPellet, &excluded))) {
              *hit = "on the way to the tube: " + *hit;
            }
          }
          if (hit) {
            rejection.why = *hit;
            continue;
          }
          GraspPlan plan;
          plan.detection = d;
          plan.X_BaseTcp_grasp = X_grasp;
          plan.approach_m = approach;
          plan.tilt_deg = tilt;
          plan.yaw_deg = yaw;
          plan.q_grasp = *q_grasp;
          plan.X_TcpPellet = X_TcpPellet;
          plan.poses_checked = rejection.poses_checked;
          return plan;
        }
      }
    }
  if (rejection.why.empty()) rejection.why = "no tool pose to try";
  return Result<GraspPlan, GraspRejection>::Fail(rejection);
}

Result<DropPlan> GraspPlanner::PlanDrop(const GraspPlan& grasp, const Eigen::Vector3d& mouth_Base,
                                        const hw::Joints& q_near) const {
  Impl& m = *impl_;
  const Eigen::Matrix3d R_grasp = grasp.X_BaseTcp_grasp.linear();
  const Eigen::Vector3d a_T = grasp.X_TcpPellet.linear().col(2);
  const Eigen::Vector3d c_T = grasp.X_TcpPellet.translation();
  const Eigen::Vector3d up = m.cfg.tube.X_BaseTube.linear().col(2);
  const double approach = m.cfg.robot.speeds.approach_m;
  std::optional<DropPlan> best;
  double best_cost = 0.0;
  std::string last = "no pose to try";
  for (const double sign : {1.0, -1.0}) {
    const Eigen::Matrix3d R0 =
        Eigen::Quaterniond::FromTwoVectors(R_grasp * a_T, sign * up).toRotationMatrix() * R_grasp;
    for (int k = 0; k < 12; ++k) {
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(hw::DegToRad(30.0 * k), up).toRotationMatrix() * R0;
      const Eigen::Vector3d p =
          mouth_Base + up * (m.options.drop_clearance_m + m.cfg.pellet.length_m / 2) - R * c_T;
      const hw::Pose X = hw::MakePose(p, R);
      hw::Pose X_above = X;
      X_above.translation().z() += approach;  // the drop command approaches along the base z
      std::string w;
      const std::optional<hw::Joints> q_above = m.Reach(X_above, q_near, &w);
      if (!q_above) {
        last = "above the tube: " + w;
        continue;
      }
      const std::optional<hw::Joints> q = m.ReachLine(X_above, X, *q_above, &w);
      if (!q) {
        last = "down to the tube: " + w;
        continue;
      }
      std::optional<std::string> hit = m.PtpCollides(q_near, *q_above, &grasp.X_TcpPellet);
      if (hit) *hit = "on the way to above the tube: " + *hit;
      for (double s = 0.0; s <= approach + 1e-9 && !hit; s += 2 * m.options.path_step_m) {
        hw::Pose Xs = X;
        Xs.translation().z() += s;
        hit = m.Collides(Xs, &grasp.X_TcpPellet, nullptr, false, false);
      }
      // After the release, empty, back to the camera home pose.
      if (!hit) {
        std::string w2;
        const std::optional<hw::Joints> q_home =
            m.Reach(m.cfg.robot.X_BaseTcp_camera_home, *q_above, &w2);
        if (!q_home) {
          hit = "the camera home pose from above the tube: " + w2;
        } else if ((hit = m.PtpCollides(*q_above, *q_home, nullptr))) {
          *hit = "on the way back from the tube: " + *hit;
        }
      }
      if (hit) {
        last = *hit;
        continue;
      }
      const double cost = (*q_above - q_near).cwiseAbs().maxCoeff();
      if (!best || cost < best_cost) {
        best = DropPlan{X, approach, *q};
        best_cost = cost;
      }
    }
  }
  if (!best) return Result<DropPlan>::Fail(last);
  return *best;
}

hw::Pose GraspPlanner::CameraLookingDownAt(const Eigen::Vector3d& p_Base, double height_m) const {
  const hw::Calibration& cal = impl_->cfg.calibration;
  const Eigen::Matrix3d R_home =
      (impl_->cfg.robot.X_BaseTcp_camera_home * cal.X_FlangeTcp.inverse() * cal.X_FlangeCamera)
          .linear();
  const Eigen::Matrix3d R =
      Eigen::Quaterniond::FromTwoVectors(R_home.col(2), -Eigen::Vector3d::UnitZ())
          .toRotationMatrix() *
      R_home;
  const hw::Pose X_BaseCamera = hw::MakePose(p_Base + height_m * Eigen::Vector3d::UnitZ(), R);
  return X_BaseCamera * cal.X_FlangeCamera.inverse() * cal.X_FlangeTcp;
}

}  // namespace binpick::control

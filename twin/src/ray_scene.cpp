#include "ray_scene.hpp"

#include <algorithm>
#include <cmath>

namespace binpick::twin::internal {

namespace {

constexpr double kEpsilon = 1e-9;  // m: hits closer than this to the origin are the origin's own

// Ray in the solid's frame: the nearest entry t > kEpsilon and the local outward normal.
bool HitBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& s,
            double t_max, double* t_hit, Eigen::Vector3d* n_local) {
  double t_near = -1e300;
  double t_far = 1e300;
  int axis = -1;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-15) {
      if (std::abs(o[i]) > s[i]) return false;
      continue;
    }
    double t1 = (-s[i] - o[i]) / d[i];
    double t2 = (s[i] - o[i]) / d[i];
    if (t1 > t2) std::swap(t1, t2);
    if (t1 > t_near) {
      t_near = t1;
      axis = i;
    }
    t_far = std::min(t_far, t2);
    if (t_near > t_far) return false;
  }
  // An origin inside the box (t_near <= 0) does not see its inside faces.
  if (axis < 0 || t_near <= kEpsilon || t_near > t_max) return false;
  *t_hit = t_near;
  *n_local = Eigen::Vector3d::Zero();
  (*n_local)[axis] = d[axis] > 0 ? -1.0 : 1.0;
  return true;
}

bool HitCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double r, double h,
                 double t_max, double* t_hit, Eigen::Vector3d* n_local) {
  // An origin inside does not see the inside faces (as for boxes).
  if (o.x() * o.x() + o.y() * o.y() < r * r && std::abs(o.z()) <= h) return false;
  bool hit = false;
  double best = t_max;
  // The curved side.
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a > 1e-18) {
    const double b = o.x() * d.x() + o.y() * d.y();
    const double c = o.x() * o.x() + o.y() * o.y() - r * r;
    const double disc = b * b - a * c;
    if (disc >= 0.0) {
      const double t = (-b - std::sqrt(disc)) / a;
      if (t > kEpsilon && t <= best && std::abs(o.z() + t * d.z()) <= h) {
        best = t;
        *n_local = Eigen::Vector3d(o.x() + t * d.x(), o.y() + t * d.y(), 0.0) / r;
        hit = true;
      }
    }
  }
  // The flat ends.
  if (std::abs(d.z()) > 1e-15) {
    for (const double z : {h, -h}) {
      const double t = (z - o.z()) / d.z();
      if (t <= kEpsilon || t > best) continue;
      const double x = o.x() + t * d.x();
      const double y = o.y() + t * d.y();
      if (x * x + y * y <= r * r) {
        best = t;
        *n_local = Eigen::Vector3d(0, 0, z > 0 ? 1.0 : -1.0);
        hit = true;
      }
    }
  }
  if (hit) *t_hit = best;
  return hit;
}

bool HitSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double r, double t_max,
               double* t_hit, Eigen::Vector3d* n_local) {
  const double c = o.squaredNorm() - r * r;
  if (c < 0.0) return false;  // an origin inside does not see the inside
  const double b = o.dot(d);
  const double disc = b * b - c;
  if (disc < 0.0) return false;
  const double t = -b - std::sqrt(disc);
  if (t <= kEpsilon || t > t_max) return false;
  *t_hit = t;
  *n_local = (o + t * d) / r;
  return true;
}

bool HitPlane(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, double* t_hit,
              Eigen::Vector3d* n_local) {
  if (d.z() >= -1e-15 || o.z() <= 0.0) return false;  // seen from above only
  const double t = -o.z() / d.z();
  if (t <= kEpsilon || t > t_max) return false;
  *t_hit = t;
  *n_local = Eigen::Vector3d(0, 0, 1);
  return true;
}

// Whether the ray can meet the solid's bounding sphere within (0, t_max].
bool MayHit(const RaySolid& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max) {
  if (s.bound_radius <= 0.0) return true;
  const Eigen::Vector3d oc = s.centre - o;
  const double along = std::clamp(oc.dot(d), 0.0, t_max);
  return (oc - along * d).squaredNorm() <= s.bound_radius * s.bound_radius;
}

}  // namespace

RayScene RayScene::FromWorld(const mjModel* m, const mjData* data, unsigned group_mask,
                             const hw::Pose& X_FrameBase) {
  RayScene scene;
  const Eigen::Matrix3d R_FB = X_FrameBase.linear();
  const Eigen::Vector3d p_FB = X_FrameBase.translation();
  for (int g = 0; g < m->ngeom; ++g) {
    const int group = m->geom_group[g];
    if (group < 0 || group > 30 || !(group_mask & (1u << group))) continue;
    if (m->geom_rgba[4 * g + 3] <= 0.0f) continue;  // invisible
    RaySolid s;
    switch (m->geom_type[g]) {
      case mjGEOM_PLANE:
        s.shape = RaySolid::Shape::kPlane;
        break;
      case mjGEOM_BOX:
        s.shape = RaySolid::Shape::kBox;
        break;
      case mjGEOM_CYLINDER:
        s.shape = RaySolid::Shape::kCylinder;
        break;
      case mjGEOM_SPHERE:
        s.shape = RaySolid::Shape::kSphere;
        break;
      default:
        continue;
    }
    const mjtNum* mat = data->geom_xmat + 9 * g;
    Eigen::Matrix3d R_BG;
    R_BG << mat[0], mat[1], mat[2], mat[3], mat[4], mat[5], mat[6], mat[7], mat[8];
    const Eigen::Vector3d p_BG(data->geom_xpos[3 * g], data->geom_xpos[3 * g + 1],
                               data->geom_xpos[3 * g + 2]);
    s.R = R_FB * R_BG;
    s.centre = R_FB * p_BG + p_FB;
    s.half_size =
        Eigen::Vector3d(m->geom_size[3 * g], m->geom_size[3 * g + 1], m->geom_size[3 * g + 2]);
    if (s.shape == RaySolid::Shape::kCylinder) s.half_size.z() = s.half_size.y();
    s.bound_radius = s.shape == RaySolid::Shape::kPlane ? 0.0 : m->geom_rbound[g];
    // The visible colour's brightness stands for the diffuse reflectance: the camera renders the
    // same colours, so the two sensors see the same materials.
    const float* rgba = m->geom_rgba + 4 * g;
    s.reflectance = 0.2126 * rgba[0] + 0.7152 * rgba[1] + 0.0722 * rgba[2];
    s.geom = g;
    scene.solids_.push_back(s);
  }
  return scene;
}

std::optional<RayHit> RayScene::Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                                     double t_max, const std::vector<int>& candidates) const {
  std::optional<RayHit> best;
  double limit = t_max;
  for (const int i : candidates) {
    const RaySolid& s = solids_[static_cast<std::size_t>(i)];
    if (!MayHit(s, origin, dir, limit)) continue;
    const Eigen::Vector3d o = s.R.transpose() * (origin - s.centre);
    const Eigen::Vector3d d = s.R.transpose() * dir;
    double t = 0.0;
    Eigen::Vector3d n;
    bool hit = false;
    switch (s.shape) {
      case RaySolid::Shape::kPlane:
        hit = HitPlane(o, d, limit, &t, &n);
        break;
      case RaySolid::Shape::kBox:
        hit = HitBox(o, d, s.half_size, limit, &t, &n);
        break;
      case RaySolid::Shape::kCylinder:
        hit = HitCylinder(o, d, s.half_size.x(), s.half_size.z(), limit, &t, &n);
        break;
      case RaySolid::Shape::kSphere:
        hit = HitSphere(o, d, s.half_size.x(), limit, &t, &n);
        break;
    }
    if (hit && t <= limit) {
      limit = t;
      best = RayHit{t, s.R * n, i};
    }
  }
  return best;
}

bool RayScene::Blocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                       const std::vector<int>& candidates) const {
  const Eigen::Vector3d ab = b - a;
  const double length = ab.norm();
  if (length <= 2 * kEpsilon) return false;
  return Cast(a, ab / length, length - kEpsilon, candidates).has_value();
}

std::vector<int> RayScene::InBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) const {
  std::vector<int> out;
  for (std::size_t i = 0; i < solids_.size(); ++i) {
    const RaySolid& s = solids_[i];
    if (s.bound_radius > 0.0) {
      const Eigen::Vector3d nearest = s.centre.cwiseMax(lo).cwiseMin(hi);
      if ((nearest - s.centre).squaredNorm() > s.bound_radius * s.bound_radius) continue;
    }
    out.push_back(static_cast<int>(i));
  }
  return out;
}

}  // namespace binpick::twin::internal

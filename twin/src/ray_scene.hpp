// Exact ray casts against the cell's visible solids (planes, boxes, cylinders, spheres), for the
// laser scanner's synthetic profiles. Private to the twin.
//
// A RayScene is a snapshot of the world's geoms in one frame (the sensor's): casting many rays
// from the same sensor pose then costs a bounding-sphere test per candidate and an exact test
// for the few whose sphere the ray meets. MuJoCo's mj_ray does the same job for every geom of
// the model and every ray, which is too slow for 1280 points a profile at hundreds of profiles a
// second.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <mujoco/mujoco.h>

#include <binpick/hw/pose.hpp>

namespace binpick::twin::internal {

struct RaySolid {
  enum class Shape { kPlane, kBox, kCylinder, kSphere };
  Shape shape = Shape::kBox;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // solid frame in the scene frame
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d half_size =
      Eigen::Vector3d::Zero();  // box: half extents; cylinder: r, -, h/2; sphere: r
  double bound_radius = 0.0;    // 0: unbounded (planes)
  double reflectance = 0.5;     // diffuse, 0..1
  int geom = -1;                // MuJoCo geom id
};

struct RayHit {
  double t = 0.0;                                    // distance along the unit direction, m
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // outward, unit, in the scene frame
  int solid = -1;                                    // index into RayScene::Solids()
};

class RayScene {
 public:
  /// The geoms of the given groups (a bit per group) as solids in the frame X_FrameBase
  /// (the scene's frame, seen from the world's base frame). Other geom types (capsules,
  /// meshes) are not in the twin's cell and are skipped.
  static RayScene FromWorld(const mjModel* model, const mjData* data, unsigned group_mask,
                            const hw::Pose& X_FrameBase);

  const std::vector<RaySolid>& Solids() const { return solids_; }

  /// The nearest hit along origin + t * dir (dir a unit vector) with t in (0, t_max], among the
  /// solids listed in `candidates` (indices into Solids()).
  std::optional<RayHit> Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                             double t_max, const std::vector<int>& candidates) const;
  /// Whether anything among `candidates` lies on the open segment from a to b.
  bool Blocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
               const std::vector<int>& candidates) const;

  /// Indices of the solids whose bounding sphere meets the axis-aligned box [lo, hi] (scene
  /// frame); unbounded solids always.
  std::vector<int> InBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) const;

 private:
  std::vector<RaySolid> solids_;
};

}  // namespace binpick::twin::internal

// MuJoCo's OpenGL renderer on an OSMesa context: pictures without a display or a GPU.
#pragma once

#include <memory>
#include <vector>

#include <mujoco/mujoco.h>

namespace binpick::twin::internal {

/// An RGB picture, rows top to bottom.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<unsigned char> rgb;  // width * height * 3
};

/// Renders one model's scenes offscreen. Owns an OSMesa context and MuJoCo's GPU-side context;
/// makes its context current on the calling thread for each call. Not thread-safe.
class OffscreenRenderer {
 public:
  /// Throws binpick::Error when OSMesa or MuJoCo cannot make a context of that size.
  /// `stacks`: the subdivisions of MuJoCo's built-in shapes along their axes (0: the model's
  /// own, vis.quality.numstacks), at least 2 (a cylinder's caps get half as many rings, and
  /// none would leave them undrawable). A cylinder's or a box's side is straight along its axis:
  /// 2 draw its shape (the lighting, computed per vertex, is coarser along it); spheres,
  /// capsules and ellipsoids need more.
  OffscreenRenderer(const mjModel* model, int width, int height, int stacks = 0);
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  /// The scene as the camera sees it; `option` chooses what is drawn (geom groups).
  RgbImage Render(const mjModel* model, mjData* data, mjvCamera& camera, const mjvOption& option);

  /// The scene through an OpenGL camera given directly (pose and frustum: any orientation, an
  /// exact field of view), with extra geoms drawn into it (markers; may be empty) and the
  /// model's lights scaled by light_scale.
  RgbImage Render(const mjModel* model, mjData* data, const mjvGLCamera& gl_camera,
                  const mjvOption& option, const std::vector<mjvGeom>& extra,
                  float light_scale = 1.0f);

 private:
  RgbImage Draw();  // renders the scene as updated and reads it back
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::twin::internal

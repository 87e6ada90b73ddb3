#include "offscreen_renderer.hpp"

#include <algorithm>
#include <string>

#include <GL/osmesa.h>

#include <binpick/hw/errors.hpp>

namespace binpick::twin::internal {

struct OffscreenRenderer::Impl {
  OSMesaContext gl = nullptr;
  std::vector<unsigned char>
      framebuffer;  // OSMesa's window buffer (unused: MuJoCo draws offscreen)
  int width = 0;
  int height = 0;
  mjvScene scene{};
  mjrContext context{};
  bool scene_made = false;
  bool context_made = false;

  void MakeCurrent() {
    if (!OSMesaMakeCurrent(gl, framebuffer.data(), GL_UNSIGNED_BYTE, width, height))
      throw Error("twin: cannot make the OSMesa context current");
  }
};

OffscreenRenderer::OffscreenRenderer(const mjModel* model, int width, int height, int stacks)
    : impl_(std::make_unique<Impl>()) {
  if (width < 1 || height < 1 || width > 8192 || height > 8192) {
    throw Error("twin: a picture must be 1 to 8192 pixels each way, got " + std::to_string(width) +
                " x " + std::to_string(height));
  }
  if (stacks < 0 || stacks == 1 || stacks > 256) {
    throw Error("twin: a renderer's shapes take 2 to 256 stacks (0: the model's), got " +
                std::to_string(stacks));
  }
  Impl& r = *impl_;
  r.width = width;
  r.height = height;
  r.gl = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (!r.gl) throw Error("twin: OSMesa cannot create an OpenGL context");
  r.framebuffer.resize(static_cast<std::size_t>(width) * height * 4);
  r.MakeCurrent();
  mjv_defaultScene(&r.scene);
  mjv_makeScene(model, &r.scene, 2000);
  r.scene_made = true;
  mjr_defaultContext(&r.context);
  // The offscreen buffer's size and the shapes' subdivisions come from the model's visual
  // settings, read when the context is made: make them ours for that call.
  mjModel* m = const_cast<mjModel*>(model);
  const int old_width = m->vis.global.offwidth;
  const int old_height = m->vis.global.offheight;
  const int old_stacks = m->vis.quality.numstacks;
  m->vis.global.offwidth = width;
  m->vis.global.offheight = height;
  if (stacks > 0) m->vis.quality.numstacks = stacks;
  mjr_makeContext(model, &r.context, mjFONTSCALE_100);
  m->vis.global.offwidth = old_width;
  m->vis.global.offheight = old_height;
  m->vis.quality.numstacks = old_stacks;
  r.context_made = true;
  if (r.context.offWidth < width || r.context.offHeight < height) {
    throw Error("twin: the renderer got a " + std::to_string(r.context.offWidth) + " x " +
                std::to_string(r.context.offHeight) + " offscreen buffer, not " +
                std::to_string(width) + " x " + std::to_string(height));
  }
  mjr_setBuffer(mjFB_OFFSCREEN, &r.context);
}

OffscreenRenderer::~OffscreenRenderer() {
  Impl& r = *impl_;
  if (r.gl) OSMesaMakeCurrent(r.gl, r.framebuffer.data(), GL_UNSIGNED_BYTE, r.width, r.height);
  if (r.context_made) mjr_freeContext(&r.context);
  if (r.scene_made) mjv_freeScene(&r.scene);
  if (r.gl) OSMesaDestroyContext(r.gl);
}

RgbImage OffscreenRenderer::Render(const mjModel* model, mjData* data, mjvCamera& camera,
                                   const mjvOption& option) {
  Impl& r = *impl_;
  r.MakeCurrent();
  mjr_setBuffer(mjFB_OFFSCREEN, &r.context);
  mjv_updateScene(model, data, &option, nullptr, &camera, mjCAT_ALL, &r.scene);
  return Draw();
}

RgbImage OffscreenRenderer::Render(const mjModel* model, mjData* data, const mjvGLCamera& gl_camera,
                                   const mjvOption& option, const std::vector<mjvGeom>& extra,
                                   float light_scale) {
  Impl& r = *impl_;
  r.MakeCurrent();
  mjr_setBuffer(mjFB_OFFSCREEN, &r.context);
  mjvCamera camera;
  mjv_defaultCamera(&camera);
  mjv_updateScene(model, data, &option, nullptr, &camera, mjCAT_ALL, &r.scene);
  // Both eyes (mono rendering uses their average) through the given camera.
  r.scene.camera[0] = gl_camera;
  r.scene.camera[1] = gl_camera;
  for (int i = 0; i < r.scene.nlight; ++i) {
    for (int c = 0; c < 3; ++c) {
      r.scene.lights[i].ambient[c] *= light_scale;
      r.scene.lights[i].diffuse[c] *= light_scale;
      r.scene.lights[i].specular[c] *= light_scale;
    }
  }
  for (const mjvGeom& g : extra) {
    if (r.scene.ngeom >= r.scene.maxgeom) break;
    r.scene.geoms[r.scene.ngeom++] = g;
  }
  return Draw();
}

RgbImage OffscreenRenderer::Draw() {
  Impl& r = *impl_;
  const mjrRect viewport{0, 0, r.width, r.height};
  mjr_render(viewport, &r.scene, &r.context);
  RgbImage image;
  image.width = r.width;
  image.height = r.height;
  image.rgb.resize(static_cast<std::size_t>(r.width) * r.height * 3);
  mjr_readPixels(image.rgb.data(), nullptr, viewport, &r.context);
  // OpenGL's rows run bottom to top.
  const std::size_t row = static_cast<std::size_t>(r.width) * 3;
  for (int y = 0; y < r.height / 2; ++y) {
    std::swap_ranges(image.rgb.begin() + static_cast<std::ptrdiff_t>(y * row),
                     image.rgb.begin() + static_cast<std::ptrdiff_t>((y + 1) * row),
                     image.rgb.begin() + static_cast<std::ptrdiff_t>((r.height - 1 - y) * row));
  }
  return image;
}

}  // namespace binpick::twin::internal

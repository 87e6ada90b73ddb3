#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

#include <binpick/hw/errors.hpp>
#include <binpick/twin/sim_camera.hpp>

#include "cell_layout.hpp"
#include "offscreen_renderer.hpp"
#include "world_access.hpp"

namespace binpick::twin {

namespace {

constexpr double kNear = 0.02;  // m: the frustum's near and far planes
constexpr double kFar = 5.0;

// OpenCV's lens distortion of normalised coordinates.
Eigen::Vector2d Distort(const Eigen::Vector2d& p, const std::array<double, 5>& d) {
  const double x = p.x();
  const double y = p.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
  return {x * radial + 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x),
          y * radial + d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y};
}

// Its inverse by fixed-point iteration (as cv::undistortPoints does).
Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted, const std::array<double, 5>& d) {
  Eigen::Vector2d p = distorted;
  for (int i = 0; i < 20; ++i) {
    const double x = p.x();
    const double y = p.y();
    const double r2 = x * x + y * y;
    const double radial = 1.0 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
    const Eigen::Vector2d tangential(2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x),
                                     d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y);
    p = (distorted - tangential) / radial;
  }
  return p;
}

// splitmix64: the seed, the frame and the pixel make the noise, and nothing else does.
std::uint64_t Mix(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// The standard normal's quantiles at (k + 1/2) / 65536: a 16-bit draw indexes it, so that one
// 64-bit hash gives four pixels their noise without a logarithm or a sine (Box-Muller cost a
// third of a frame). The tails stop at 4.3 sigma, past which a sensor's 8 bits see nothing.
const std::array<float, 65536>& NormalQuantiles() {
  static const std::array<float, 65536> table = [] {
    std::array<float, 65536> q{};
    for (std::size_t k = 0; k < q.size(); ++k) {
      const double p = (static_cast<double>(k) + 0.5) / static_cast<double>(q.size());
      // Acklam's rational approximation, then Newton steps on the normal's distribution.
      const double lo = 0.02425;
      double x = 0.0;
      if (p < lo || p > 1.0 - lo) {
        const double t = std::sqrt(-2.0 * std::log(p < lo ? p : 1.0 - p));
        x = (((((-7.784894002430293e-03 * t - 3.223964580411365e-01) * t - 2.400758277161838e+00) *
                   t -
               2.549732539343734e+00) *
                  t +
              4.374664141464968e+00) *
                 t +
             2.938163982698783e+00) /
            ((((7.784695709041462e-03 * t + 3.224671290700398e-01) * t + 2.445134137142996e+00) *
                  t +
              3.754408661907416e+00) *
                 t +
             1.0);
        if (p > 1.0 - lo) x = -x;
      } else {
        const double u = p - 0.5;
        const double r = u * u;
        x = (((((-3.969683028665376e+01 * r + 2.209460984245205e+02) * r - 2.759285104469687e+02) *
                   r +
               1.383577518672690e+02) *
                  r -
              3.066479806614716e+01) *
                 r +
             2.506628277459239e+00) *
            u /
            (((((-5.447609879822406e+01 * r + 1.615858368580409e+02) * r - 1.556989798598866e+02) *
                   r +
               6.680131188771972e+01) *
                  r -
              1.328068155288572e+01) *
                 r +
             1.0);
      }
      for (int i = 0; i < 2; ++i) {
        const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
        const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * 3.141592653589793);
        x -= (cdf - p) / pdf;
      }
      q[k] = static_cast<float>(x);
    }
    return q;
  }();
  return table;
}

// What MuJoCo's scene update reads of the world (with the camera's options: no contacts,
// forces, sites, tendons, skins or rangefinders drawn), copied into `to`: the positions and
// orientations the last step computed, as they are. mj_copyData copied all of mjData, its solver
// stack included (68 MB for 60 pellets, as SolverSizesFor sizes it), at every grab: a
// twentieth of a clearing's time.
void CopyForRendering(const mjModel* m, const mjData* from, mjData* to) {
  auto copy = [](const mjtNum* src, mjtNum* dst, int n) {
    if (n > 0) std::copy_n(src, n, dst);
  };
  to->time = from->time;
  copy(from->qpos, to->qpos, m->nq);
  copy(from->mocap_pos, to->mocap_pos, 3 * m->nmocap);
  copy(from->mocap_quat, to->mocap_quat, 4 * m->nmocap);
  copy(from->xpos, to->xpos, 3 * m->nbody);
  copy(from->xquat, to->xquat, 4 * m->nbody);
  copy(from->xmat, to->xmat, 9 * m->nbody);
  copy(from->xipos, to->xipos, 3 * m->nbody);
  copy(from->ximat, to->ximat, 9 * m->nbody);
  copy(from->geom_xpos, to->geom_xpos, 3 * m->ngeom);
  copy(from->geom_xmat, to->geom_xmat, 9 * m->ngeom);
  copy(from->site_xpos, to->site_xpos, 3 * m->nsite);
  copy(from->site_xmat, to->site_xmat, 9 * m->nsite);
  copy(from->cam_xpos, to->cam_xpos, 3 * m->ncam);
  copy(from->cam_xmat, to->cam_xmat, 9 * m->ncam);
  copy(from->light_xpos, to->light_xpos, 3 * m->nlight);
  copy(from->light_xdir, to->light_xdir, 3 * m->nlight);
  copy(from->subtree_com, to->subtree_com, 3 * m->nbody);
  to->ncon = 0;
  to->ne = 0;
  to->nf = 0;
  to->nefc = 0;
}

}  // namespace

struct SimulatedCamera::Impl {
  std::unique_ptr<internal::OffscreenRenderer> renderer;
  // The world as it was at the grab: copied under the world's lock, rendered outside it, so that
  // an arm driven on another thread is held up for the copy only.
  std::unique_ptr<mjData, void (*)(mjData*)> snapshot{nullptr, mj_deleteData};
  int render_width = 0;
  int render_height = 0;
  double render_focal = 0.0;        // px, square pixels
  std::vector<float> map_u, map_v;  // per output pixel: where to sample the rendering
  std::vector<float> luminance;     // the rendering's brightness, 0..1
};

SimulatedCamera::SimulatedCamera(const hw::CellConfig& config, const CellWorld& world,
                                 CameraOptions options)
    : hw::Camera("camera"),
      config_(config),
      world_(world),
      options_(std::move(options)),
      X_FlangeCamera_(config.calibration.X_FlangeCamera * options_.mount_error),
      exposure_(config.camera.exposure),
      gain_db_(config.camera.gain_db),
      impl_(std::make_unique<Impl>()) {}

SimulatedCamera::~SimulatedCamera() { ShutdownNoThrow(); }

Eigen::Vector2d SimulatedCamera::Project(const Eigen::Vector3d& p_Camera) const {
  const hw::CameraIntrinsics& k = config_.camera.intrinsics;
  const Eigen::Vector2d d = Distort(
      Eigen::Vector2d(p_Camera.x() / p_Camera.z(), p_Camera.y() / p_Camera.z()), k.distortion);
  return {k.fx_px * d.x() + k.cx_px, k.fy_px * d.y() + k.cy_px};
}

hw::Pose SimulatedCamera::X_BaseCamera() const { return world_.FlangePose() * X_FlangeCamera_; }

void SimulatedCamera::OnConfigure() {
  const hw::CameraIntrinsics& k = config_.camera.intrinsics;
  if (k.width_px < 16 || k.height_px < 16 || k.width_px > 8192 || k.height_px > 8192 ||
      !(k.fx_px > 0.0) || !(k.fy_px > 0.0)) {
    throw ConfigError(
        "camera.intrinsics: the twin camera needs 16 to 8192 pixels each way and "
        "positive focal lengths");
  }
  Impl& r = *impl_;
  const std::size_t n =
      static_cast<std::size_t>(k.width_px) * static_cast<std::size_t>(k.height_px);
  // Each output pixel's undistorted ray, and how far out the rays go.
  std::vector<Eigen::Vector2d> rays(n);
  double max_x = 0.0;
  double max_y = 0.0;
  for (int v = 0; v < k.height_px; ++v) {
    for (int u = 0; u < k.width_px; ++u) {
      const Eigen::Vector2d ray = Undistort(
          Eigen::Vector2d((u - k.cx_px) / k.fx_px, (v - k.cy_px) / k.fy_px), k.distortion);
      rays[static_cast<std::size_t>(v) * static_cast<std::size_t>(k.width_px) +
           static_cast<std::size_t>(u)] = ray;
      max_x = std::max(max_x, std::abs(ray.x()));
      max_y = std::max(max_y, std::abs(ray.y()));
    }
  }
  // The ideal rendering: square pixels at the larger focal length, centred, covering every ray
  // with a pixel to spare for the interpolation.
  r.render_focal = std::max(k.fx_px, k.fy_px);
  r.render_width = 2 * static_cast<int>(std::ceil(max_x * r.render_focal)) + 4;
  r.render_height = 2 * static_cast<int>(std::ceil(max_y * r.render_focal)) + 4;
  if (r.render_width > 8192 || r.render_height > 8192) {
    throw ConfigError(
        "camera.intrinsics: the distortion widens the field beyond what the twin "
        "can render (" +
        std::to_string(r.render_width) + " x " + std::to_string(r.render_height) + " px)");
  }
  r.map_u.resize(n);
  r.map_v.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    // OpenGL's pixel i spans [i, i + 1): its centre is at i + 0.5 from the edge.
    r.map_u[i] = static_cast<float>(0.5 * r.render_width - 0.5 + r.render_focal * rays[i].x());
    r.map_v[i] = static_cast<float>(0.5 * r.render_height - 0.5 + r.render_focal * rays[i].y());
  }
  // MuJoCo draws each built-in shape in vis.quality.numstacks rings along its axis (16), a
  // cylinder's end caps in half as many: a pellet's straight side as 16 identical rings, a
  // frame's geometry many times what it shows. Two draw cylinders and boxes (one ring a side,
  // one per cap; one would leave the caps with none); the arm's capsules get 4 (domed ends of
  // two rings each); spheres and ellipsoids (targets, markers) keep the model's. Sites are not
  // drawn (see Grab).
  const mjModel* model = internal::WorldAccess::Model(world_);
  int stacks = options_.markers.empty() ? 2 : 0;
  for (int g = 0; g < model->ngeom && stacks != 0; ++g) {
    const int type = model->geom_type[g];
    if (type == mjGEOM_SPHERE || type == mjGEOM_ELLIPSOID) stacks = 0;
    if (type == mjGEOM_CAPSULE) stacks = 4;
  }
  r.renderer =
      std::make_unique<internal::OffscreenRenderer>(model, r.render_width, r.render_height, stacks);
  r.snapshot.reset(mj_makeData(internal::WorldAccess::Model(world_)));
  if (!r.snapshot) throw Error("camera: MuJoCo cannot allocate the data for a snapshot");
}

void SimulatedCamera::OnCleanup() {
  impl_->renderer.reset();
  impl_->snapshot.reset();
}

void SimulatedCamera::SetExposure(std::chrono::microseconds exposure) {
  if (State() == hw::LifecycleState::kUnconfigured) {
    throw LifecycleError("camera: SetExposure needs the camera configured");
  }
  if (exposure.count() < 20 || exposure.count() > 10'000'000) {
    throw DeviceError("camera: exposure " + std::to_string(exposure.count()) +
                      " us is outside 20 .. 10000000 us");
  }
  exposure_ = exposure;
}

void SimulatedCamera::SetGain(double gain_db) {
  if (State() == hw::LifecycleState::kUnconfigured) {
    throw LifecycleError("camera: SetGain needs the camera configured");
  }
  if (!(gain_db >= 0.0 && gain_db <= 24.0)) {
    throw DeviceError("camera: gain " + std::to_string(gain_db) + " dB is outside 0 .. 24 dB");
  }
  gain_db_ = gain_db;
}

hw::CameraInfo SimulatedCamera::Info() const {
  hw::CameraInfo info;
  info.model = "Basler ace (twin)";
  info.serial = "twin-" + std::to_string(options_.seed);
  info.width = config_.camera.intrinsics.width_px;
  info.height = config_.camera.intrinsics.height_px;
  return info;
}

hw::Image SimulatedCamera::Grab(std::chrono::milliseconds /*timeout*/) {
  RequireActive("Grab");
  Impl& r = *impl_;
  const hw::CameraIntrinsics& k = config_.camera.intrinsics;
  const mjModel* m = internal::WorldAccess::Model(world_);
  mjData* d = r.snapshot.get();
  hw::Pose X_BC;
  double time_s = 0.0;
  {
    std::lock_guard lock(world_.Mutex());
    CopyForRendering(m, internal::WorldAccess::Data(world_), d);
    X_BC = X_BaseCamera();
    time_s = world_.Time();
  }

  // The camera: OpenCV's optical frame (z along the view, y down) as OpenGL's (forward, up).
  const Eigen::Vector3d pos = X_BC.translation();
  const Eigen::Vector3d forward = X_BC.linear().col(2);
  const Eigen::Vector3d up = -X_BC.linear().col(1);
  mjvGLCamera gl{};
  for (int i = 0; i < 3; ++i) {
    gl.pos[i] = static_cast<float>(pos[i]);
    gl.forward[i] = static_cast<float>(forward[i]);
    gl.up[i] = static_cast<float>(up[i]);
  }
  gl.frustum_near = static_cast<float>(kNear);
  gl.frustum_far = static_cast<float>(kFar);
  gl.frustum_top = static_cast<float>(kNear * 0.5 * r.render_height / r.render_focal);
  gl.frustum_bottom = -gl.frustum_top;
  gl.frustum_center = 0.0f;

  mjvOption option;
  mjv_defaultOption(&option);
  // What a camera sees: the geoms of these groups, and neither sites nor tendons, skins or
  // rangefinder rays (MuJoCo's aids, on by default; nor are their data copied for the render).
  for (int g = 0; g < mjNGROUP; ++g) option.geomgroup[g] = option.sitegroup[g] = 0;
  option.flags[mjVIS_TENDON] = 0;
  option.flags[mjVIS_SKIN] = 0;
  option.flags[mjVIS_RANGEFINDER] = 0;
  option.geomgroup[internal::kFixedGroup] = 1;
  option.geomgroup[internal::kRobotGroup] = 1;
  option.geomgroup[internal::kPelletGroup] = 1;
  std::vector<mjvGeom> markers;
  for (const CameraOptions::Marker& marker : options_.markers) {
    mjvGeom g;
    const mjtNum size[3] = {marker.radius_m, marker.radius_m, marker.radius_m};
    const mjtNum at[3] = {marker.p_Base.x(), marker.p_Base.y(), marker.p_Base.z()};
    const float white[4] = {1.0f, 1.0f, 1.0f, 1.0f};
    mjv_initGeom(&g, mjGEOM_SPHERE, size, at, nullptr, white);
    g.emission = 1.0f;  // as bright as white can be, whatever the light
    g.category = mjCAT_DECOR;
    markers.push_back(g);
  }
  const internal::RgbImage rendered =
      r.renderer->Render(m, d, gl, option, markers, static_cast<float>(options_.light_scale));

  // Brightness, 0..1 (the renderer's colours are linear in the light).
  const std::size_t rn =
      static_cast<std::size_t>(rendered.width) * static_cast<std::size_t>(rendered.height);
  r.luminance.resize(rn);
  for (std::size_t i = 0; i < rn; ++i) {
    const unsigned char* px = &rendered.rgb[3 * i];
    r.luminance[i] = (0.2126f * px[0] + 0.7152f * px[1] + 0.0722f * px[2]) / 255.0f;
  }

  hw::Image image;
  image.frame_id = ++frames_;
  image.stamp = hw::FromSeconds(time_s);
  image.width = k.width_px;
  image.height = k.height_px;
  const std::size_t n =
      static_cast<std::size_t>(k.width_px) * static_cast<std::size_t>(k.height_px);
  image.pixels.resize(n);
  const double exposure_scale = static_cast<double>(exposure_.count()) /
                                static_cast<double>(options_.reference_exposure.count());
  const double gain = std::pow(10.0, gain_db_ / 20.0);
  const double well = options_.full_well_electrons;
  const double read2 = options_.read_noise_electrons * options_.read_noise_electrons;
  const std::uint64_t frame_key = Mix(options_.seed) ^ (image.frame_id * 0xD6E8FEB86659FD93ull);
  const int rw = rendered.width;
  auto sample = [&](std::size_t i) {
    // Bilinear sample of the rendering where this pixel's ray falls.
    const float u = r.map_u[i];
    const float v = r.map_v[i];
    const int u0 = std::clamp(static_cast<int>(u), 0, rw - 2);
    const int v0 = std::clamp(static_cast<int>(v), 0, rendered.height - 2);
    const float fu = std::clamp(u - static_cast<float>(u0), 0.0f, 1.0f);
    const float fv = std::clamp(v - static_cast<float>(v0), 0.0f, 1.0f);
    const float* row0 = &r.luminance[static_cast<std::size_t>(v0) * static_cast<std::size_t>(rw)];
    const float* row1 = row0 + rw;
    return (1 - fv) * ((1 - fu) * row0[u0] + fu * row0[u0 + 1]) +
           fv * ((1 - fu) * row1[u0] + fu * row1[u0 + 1]);
  };
  // Charge collected, noise on it, the full well, then the gain to 8 bits.
  auto to_dn = [&](float l, double z) {
    double electrons = std::min(well, static_cast<double>(l) * well * exposure_scale);
    if (options_.noise)
      electrons = std::clamp(electrons + std::sqrt(electrons + read2) * z, 0.0, well);
    const double dn = electrons / well * 255.0 * gain;
    return static_cast<std::uint8_t>(std::min(255.0, dn + 0.5));
  };
  // Pixels in fours: one hash gives each its 16-bit draw of the noise. Each pixel's value
  // depends on its index alone, so the pixels are split in two halves, one on another thread
  // (the grab waits for both): the same image, sooner on two cores.
  const std::array<float, 65536>& quantiles = NormalQuantiles();
  auto pixels = [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; i += 4) {
      const std::uint64_t h = options_.noise ? Mix(frame_key + i) : 0;
      for (std::size_t j = i; j < std::min(end, i + 4); ++j) {
        const double z =
            options_.noise ? quantiles[static_cast<std::uint16_t>(h >> (16 * (j - i)))] : 0.0;
        image.pixels[j] = to_dn(sample(j), z);
      }
    }
  };
  const std::size_t half = (n / 2) & ~std::size_t{3};  // a multiple of 4: the same groups of four
  std::thread other(pixels, half, n);
  pixels(0, half);
  other.join();
  return image;
}

}  // namespace binpick::twin

#include <algorithm>
#include <cmath>
#include <string>

#include <binpick/hw/errors.hpp>
#include <binpick/twin/arm_model.hpp>
#include <binpick/twin/sim_scanner.hpp>

#include "cell_layout.hpp"
#include "ray_scene.hpp"
#include "world_access.hpp"

namespace binpick::twin {

namespace {

constexpr double kMaxIntensity = 1023.0;  // the device's intensity is 10 bits

// Rounds to the device's raw grid (k per unit) about `offset`.
float Quantise(double value, double offset, double k) {
  return static_cast<float>(std::round((value - offset) / k) * k + offset);
}

}  // namespace

LaserOptions LaserOptions::ForModel(const std::string& model) {
  LaserOptions o;
  if (const hw::ScannerModelInfo* m = hw::FindScannerModel(model)) {
    o.range_near_m = m->range_near_m;
    o.range_far_m = m->range_far_m;
    o.width_near_m = m->line_near_m;
    o.width_far_m = m->line_far_m;
  }
  if (model == "scanCONTROL2900-100") o.depth_noise_m = 10e-6;  // its coarser grid (uncertain)
  return o;
}

// ---- LaserProfiler ------------------------------------------------------------------------------

LaserProfiler::LaserProfiler(const CellWorld& world, LaserOptions options, int points_per_profile,
                             double scale_m, double offset_m)
    : world_(world),
      options_(options),
      points_(points_per_profile),
      scale_m_(scale_m),
      offset_m_(offset_m) {
  const LaserOptions& o = options_;
  if (!(o.range_near_m > 0.0) || !(o.range_far_m > o.range_near_m) || !(o.width_near_m > 0.0) ||
      !(o.width_far_m > o.width_near_m)) {
    throw Error(
        "twin scanner: the measuring range must be positive and grow, and the laser line "
        "must widen with distance");
  }
  if (!(o.triangulation_deg > 0.0 && o.triangulation_deg < 60.0)) {
    throw Error("twin scanner: triangulation angle must be between 0 and 60 deg, got " +
                std::to_string(o.triangulation_deg));
  }
  if (points_ < 2) throw Error("twin scanner: a profile needs at least 2 points");
}

LaserProfiler::~LaserProfiler() = default;

double LaserProfiler::DepthSigma(double intensity) const {
  const double i = std::max(intensity, options_.min_intensity);
  return options_.depth_noise_m * std::sqrt(std::max(1.0, options_.noise_reference_intensity / i));
}

Eigen::Vector3d LaserProfiler::Receiver() const {
  const double mid = 0.5 * (options_.range_near_m + options_.range_far_m);
  return {0.0, mid * std::tan(hw::DegToRad(options_.triangulation_deg)), 0.0};
}

std::vector<hw::ProfilePoint> LaserProfiler::Measure(const hw::Pose& X_BaseScanner,
                                                     double exposure_s,
                                                     std::mt19937_64& rng) const {
  const LaserOptions& o = options_;
  std::vector<hw::ProfilePoint> points(static_cast<std::size_t>(points_));
  // The world's visible solids in the sensor frame (the robot and its tool are left out: the
  // rays start at the sensor's front, outside its housing).
  const unsigned groups = (1u << internal::kFixedGroup) | (1u << internal::kPelletGroup);
  const internal::RayScene scene = internal::RayScene::FromWorld(
      internal::WorldAccess::Model(world_), internal::WorldAccess::Data(world_), groups,
      X_BaseScanner.inverse());

  // The fan: half-angle and virtual apex from the line's length at the ends of the range.
  const double tan_half =
      (o.width_far_m - o.width_near_m) / (2.0 * (o.range_far_m - o.range_near_m));
  const double apex_z = o.range_near_m - o.width_near_m / (2.0 * tan_half);
  const double half_angle = std::atan(tan_half);
  const Eigen::Vector3d receiver = Receiver();

  // Candidates: for the laser, solids that reach the fan's plane y = 0 within the range; for the
  // receiver's lines of sight, solids in the box spanned by the fan and the receiver.
  const double half_far = 0.5 * o.width_far_m;
  const std::vector<int> along_laser =
      scene.InBox({-half_far, 0.0, 0.0}, {half_far, 0.0, o.range_far_m});
  const std::vector<int> towards_receiver =
      scene.InBox({-half_far, std::min(0.0, receiver.y()), 0.0},
                  {half_far, std::max(0.0, receiver.y()), o.range_far_m});

  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double exposure_gain = exposure_s / o.reference_exposure_s;
  const double mid = 0.5 * (o.range_near_m + o.range_far_m);
  for (int i = 0; i < points_; ++i) {
    const double phi = -half_angle + 2.0 * half_angle * (i + 0.5) / points_;
    const Eigen::Vector3d dir(std::sin(phi), 0.0, std::cos(phi));
    // Start at the sensor's front (z = 0) on the ray from the apex.
    const Eigen::Vector3d origin(-apex_z * std::tan(phi), 0.0, 0.0);
    const double t_far = o.range_far_m / dir.z();
    const std::optional<internal::RayHit> hit = scene.Cast(origin, dir, t_far, along_laser);
    if (!hit) continue;  // nothing within the range
    const Eigen::Vector3d p = origin + hit->t * dir;
    if (p.z() < o.range_near_m) continue;  // too near: the laser stops there, out of range
    const Eigen::Vector3d n = hit->normal;
    const Eigen::Vector3d to_receiver = (receiver - p).normalized();
    if (n.dot(to_receiver) <= 0.0) continue;  // the receiver looks at the back of the surface
    if (scene.Blocked(p + 1e-7 * n, receiver, towards_receiver)) continue;  // shadowed
    const double incidence = std::max(0.0, -n.dot(dir));
    const double reflectance = scene.Solids()[static_cast<std::size_t>(hit->solid)].reflectance;
    const double intensity =
        std::min(kMaxIntensity, o.white_intensity * reflectance * incidence * exposure_gain *
                                    (mid * mid) / (p.z() * p.z()));
    if (intensity < o.min_intensity) continue;
    const double u = uniform(rng);
    if (u < std::exp(-intensity / o.dropout_intensity)) continue;
    const double z = p.z() + DepthSigma(intensity) * gauss(rng);
    if (z < o.range_near_m || z > o.range_far_m) continue;
    hw::ProfilePoint& out = points[static_cast<std::size_t>(i)];
    out.x_m = Quantise(p.x(), 0.0, scale_m_);
    out.z_m = Quantise(z, offset_m_, scale_m_);
    out.intensity = static_cast<std::uint16_t>(std::lround(intensity));
  }
  return points;
}

// ---- SimulatedScanner ---------------------------------------------------------------------------

namespace {
hw::ScannerModelInfo ModelInfo(const std::string& name) {
  if (const hw::ScannerModelInfo* m = hw::FindScannerModel(name)) return *m;
  throw ConfigError("scanner.model: unknown model '" + name + "'");
}
}  // namespace

SimulatedScanner::SimulatedScanner(const hw::CellConfig& config, const CellWorld& world,
                                   ArmCycles& arm, LaserOptions options)
    : hw::ProfileScanner("scanner"),
      config_(config),
      options_(options),
      model_(ModelInfo(config.scanner.model)),
      arm_(arm),
      profiler_(world, options, config.scanner.points_per_profile, model_.scale_m,
                model_.z_offset_m),
      X_TcpScanner_(config.calibration.X_FlangeTcp.inverse() * config.calibration.X_FlangeScanner *
                    options.mount_error),
      X_FlangeScanner_(config.calibration.X_FlangeScanner * options.mount_error),
      rng_(options.seed) {
  if (config.robot.as_built) {
    true_arm_ = std::make_unique<ArmModel>(ArmModel::DefaultModelPath(), *config.robot.as_built);
  }
  observer_ = arm.AddCycleObserver([this](const hw::RobotState& s) { OnCycle(s); });
}

SimulatedScanner::~SimulatedScanner() {
  ShutdownNoThrow();
  arm_.RemoveCycleObserver(observer_);
}

void SimulatedScanner::OnConfigure() {
  const int n = config_.scanner.points_per_profile;
  if (!hw::IsScannerResolution(n)) {
    throw ConfigError("scanner.points_per_profile: " + std::to_string(n) +
                      " is not one of 160, 320, 640, 1280");
  }
  const double rate = config_.scanner.profile_rate_hz;
  if (!(rate > 0.0) || rate > model_.max_profile_rate_hz) {
    throw ConfigError("scanner.profile_rate_hz: " + std::to_string(rate) + " Hz is outside (0, " +
                      std::to_string(model_.max_profile_rate_hz) + "] for the " + model_.name);
  }
}

void SimulatedScanner::OnDeactivate() { StopAcquisition(); }

void SimulatedScanner::StartAcquisition() {
  RequireActive("StartAcquisition");
  std::lock_guard lock(mutex_);
  acquiring_ = true;
  have_previous_ = false;
  buffer_.clear();  // a new acquisition starts empty, as the device's does
  ++generation_;
}

void SimulatedScanner::StopAcquisition() {
  std::lock_guard lock(mutex_);
  acquiring_ = false;
  ++generation_;
}

void SimulatedScanner::OnCycle(const hw::RobotState& state) {
  // The profile times in this cycle, decided under the lock; the profiles synthesised outside
  // it, so that a consumer reading meanwhile is not held up.
  const double period = 1.0 / config_.scanner.profile_rate_hz;
  const double t1 = hw::ToSeconds(state.stamp);
  hw::RobotState previous;
  std::int64_t first = 0;
  std::int64_t last = -1;
  std::uint64_t generation = 0;
  {
    std::lock_guard lock(mutex_);
    if (!acquiring_) return;
    generation = generation_;
    if (!have_previous_) {
      // The first profile is the next one on the rate's grid.
      next_index_ = static_cast<std::int64_t>(std::ceil(t1 / period - 1e-9));
      previous_ = state;
      have_previous_ = true;
      return;
    }
    previous = previous_;
    previous_ = state;
    first = next_index_;
    while (static_cast<double>(next_index_) * period <= t1 + 1e-12) ++next_index_;
    last = next_index_ - 1;
  }
  const double t0 = hw::ToSeconds(previous.stamp);
  const double exposure_s = std::chrono::duration<double>(config_.scanner.exposure).count();
  std::vector<hw::Profile> made;
  for (std::int64_t k = first; k <= last; ++k) {
    const double t = static_cast<double>(k) * period;
    if (t < t0) continue;
    const double s = t1 > t0 ? (t - t0) / (t1 - t0) : 1.0;
    hw::Pose X_BaseScanner;
    if (true_arm_) {
      // The arm as built: the joints between the two cycles, through its real kinematics.
      const hw::Joints q = previous.joints + s * (state.joints - previous.joints);
      X_BaseScanner = true_arm_->FlangePose(q) * X_FlangeScanner_;
    } else {
      X_BaseScanner = hw::Interpolate(previous.X_BaseTcp, state.X_BaseTcp, s) * X_TcpScanner_;
    }
    hw::Profile profile;
    profile.points = profiler_.Measure(X_BaseScanner, exposure_s, rng_);
    profile.stamp = hw::FromSeconds(t + options_.latency_s);
    made.push_back(std::move(profile));
  }
  if (made.empty()) return;
  {
    std::lock_guard lock(mutex_);
    if (generation != generation_) return;  // stopped (or restarted) meanwhile
    for (hw::Profile& profile : made) {
      profile.counter = counter_;
      counter_ = (counter_ + 1) & 0xFFFFFFu;  // 24-bit, wraps as the device's does
      if (buffer_.size() >= options_.buffer_profiles) {
        ++stats_.lost_profiles;  // the consumer is too slow: the device drops new profiles
        continue;
      }
      buffer_.push_back(std::move(profile));
      ++stats_.profiles;
    }
  }
  arrived_.notify_all();
}

std::vector<hw::Profile> SimulatedScanner::Read(std::size_t max_profiles,
                                                std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  arrived_.wait_for(lock, timeout, [&] { return !buffer_.empty(); });
  std::vector<hw::Profile> out;
  while (!buffer_.empty() && out.size() < max_profiles) {
    out.push_back(std::move(buffer_.front()));
    buffer_.pop_front();
  }
  return out;
}

hw::ScannerInfo SimulatedScanner::Info() const {
  hw::ScannerInfo info;
  info.model = model_.name + " (twin)";
  info.serial = "twin-" + std::to_string(options_.seed);
  info.points_per_profile = config_.scanner.points_per_profile;
  info.profile_rate_hz = config_.scanner.profile_rate_hz;
  info.range_min_m = options_.range_near_m;
  info.range_max_m = options_.range_far_m;
  info.line_width_near_m = options_.width_near_m;
  info.line_width_far_m = options_.width_far_m;
  return info;
}

hw::AcquisitionStats SimulatedScanner::Stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

}  // namespace binpick::twin

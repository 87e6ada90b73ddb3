// The twin's laser line scanner: hw::ProfileScanner on a CellWorld, modelled on a Micro-Epsilon
// scanCONTROL 2900 (REFERENCE.md).
//
// The sensor frame is the real device's: x along the laser line, z the measured distance from
// the sensor's front (measuring direction), y completing the frame. The laser is a fan in the
// x-z plane from a virtual apex behind the front, so that the line is width_near wide at the near
// end of the measuring range and width_far at the far end; its 1280 (or 640, 320, 160) points
// are evenly spread in angle across the fan. The receiving camera sits at y = baseline, looking
// at the middle of the range under the triangulation angle.
//
// What makes real scans hard is modelled:
// - shadowing: a point needs a clear line to the laser (the nearest surface along the ray) and
//   to the receiver; behind a pellet's edge the receiver sees nothing;
// - the measuring range: nothing nearer than its near end or beyond its far end (the profile is
//   empty when the whole line is out of range);
// - weak returns on black surfaces: the intensity follows the surface's diffuse reflectance,
//   the laser's incidence angle and the exposure; returns below a threshold are lost, weak ones
//   drop out at random and are noisier (depth noise grows as 1 / sqrt(intensity));
// - the device's quantisation (k per raw unit) and its own clock: profiles carry the sensor's
//   timestamp, latency_s off the robot's pose clock, and no pose.
//
// Profiles are taken at the configured rate while the robot moves: the scanner samples the
// world after each of the arm's 12 ms cycles (ArmCycles), at the exact profile times in that
// cycle, with the scanner's pose interpolated between the cycle's poses. With the simulated
// robot, simulated time only passes while it executes a command, so profiles stream only then;
// the virtual KUKA controller's arm cycles all the time.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <random>
#include <vector>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/profile_scanner.hpp>
#include <binpick/twin/arm_cycles.hpp>
#include <binpick/twin/cell_world.hpp>

namespace binpick::twin {

/// The twin scanner's optics and physics, beyond what the cell configuration says.
struct LaserOptions {
  double range_near_m = 0.070;  // measuring range along z
  double range_far_m = 0.120;
  double width_near_m = 0.042;  // laser line length at the near and far ends of the range
  double width_far_m = 0.058;
  double triangulation_deg = 20.0;  // receiver's view against the laser plane, mid-range (assumed)
  // Intensity, device units 0..1023, of a white surface met square-on at mid-range with the
  // reference exposure; it scales with reflectance, cos(incidence), exposure and 1/z^2.
  double white_intensity = 1000.0;
  double reference_exposure_s = 1e-3;
  double min_intensity = 8.0;       // weaker returns are lost
  double dropout_intensity = 12.0;  // a return of intensity I is lost with p = exp(-I / this)
  double depth_noise_m = 4e-6;      // 1 sigma of z at the reference intensity ...
  double noise_reference_intensity = 500.0;  // ... growing as sqrt(reference / I) below it
  double latency_s = 0.0;  // profile clock minus pose clock (what calibration has to find), s
  // The scanner as mounted, against the configured X_FlangeScanner (X_Configured_True): lets a
  // calibration test mount it off what the configuration believes.
  hw::Pose mount_error = hw::Pose::Identity();
  std::uint64_t seed = 1;
  std::size_t buffer_profiles = 4096;  // the acquisition buffer; more are lost (Stats())

  /// The defaults for a known scanner model: its nominal range and line (hw::ScannerModelInfo).
  static LaserOptions ForModel(const std::string& model);
};

/// One profile's points, synthesised from the world as it is now. Not thread-safe (the world is
/// read).
class LaserProfiler {
 public:
  /// scale_m and offset_m: the device's raw grid, z = offset + k * scale (REFERENCE.md).
  LaserProfiler(const CellWorld& world, LaserOptions options, int points_per_profile,
                double scale_m, double offset_m);
  ~LaserProfiler();

  /// The points the sensor at X_BaseScanner measures with the given exposure, in sensor
  /// coordinates and sensor order; `rng` draws the noise and dropouts.
  std::vector<hw::ProfilePoint> Measure(const hw::Pose& X_BaseScanner, double exposure_s,
                                        std::mt19937_64& rng) const;

  /// 1 sigma of the depth noise at this intensity, m.
  double DepthSigma(double intensity) const;
  /// The receiver's position in the sensor frame.
  Eigen::Vector3d Receiver() const;

  const LaserOptions& Options() const { return options_; }

 private:
  const CellWorld& world_;
  LaserOptions options_;
  int points_;
  double scale_m_;
  double offset_m_;
};

class ArmModel;

class SimulatedScanner final : public hw::ProfileScanner {
 public:
  /// Samples `world` while the arm moves (it registers as the arm's cycle observer, and
  /// removes itself when destroyed: make it before the arm runs). Both must outlive it. The arm is
  /// the simulated robot, or the virtual KUKA controller's arm (ControllerArm).
  SimulatedScanner(const hw::CellConfig& config, const CellWorld& world, ArmCycles& arm,
                   LaserOptions options);
  ~SimulatedScanner() override;

  void StartAcquisition() override;
  /// Waits up to `timeout` of wall-clock time: simulated time passes only inside the robot's
  /// Execute(), which may run on another thread.
  std::vector<hw::Profile> Read(std::size_t max_profiles,
                                std::chrono::milliseconds timeout) override;
  void StopAcquisition() override;
  hw::ScannerInfo Info() const override;
  hw::AcquisitionStats Stats() const override;

  /// The true pose of the scanner frame on the flange (configured pose times the mount error).
  const hw::Pose& X_FlangeScannerTrue() const { return X_FlangeScanner_; }

 protected:
  void OnConfigure() override;
  void OnActivate() override {}
  void OnDeactivate() override;
  void OnCleanup() override {}

 private:
  void OnCycle(const hw::RobotState& state);

  hw::CellConfig config_;
  LaserOptions options_;
  hw::ScannerModelInfo model_;
  ArmCycles& arm_;
  int observer_ = -1;
  LaserProfiler profiler_;
  hw::Pose X_TcpScanner_;
  hw::Pose X_FlangeScanner_;
  std::mt19937_64 rng_;
  // The arm as built (config.robot.as_built): where the scanner really is for the joint values
  // the robot reports; without one, the reported pose is the true one.
  std::unique_ptr<ArmModel> true_arm_;

  // rng_, profiler_ and true_arm_ are used on the arm's thread only. What follows is shared
  // with the consumer: guarded.
  mutable std::mutex mutex_;
  std::condition_variable arrived_;
  bool acquiring_ = false;
  std::uint64_t generation_ = 0;  // bumped by Start/StopAcquisition: profiles of an old one drop
  bool have_previous_ = false;
  hw::RobotState previous_;
  std::int64_t next_index_ = 0;  // profile number on the rate's grid (0 at t = 0)
  std::uint32_t counter_ = 0;    // 24-bit device counter
  std::deque<hw::Profile> buffer_;
  hw::AcquisitionStats stats_;
};

}  // namespace binpick::twin

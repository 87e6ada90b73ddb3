// The twin's 2D camera: hw::Camera on a CellWorld, modelled on a Basler ace (mono 8-bit).
//
// The picture is MuJoCo's rendering of the cell (OSMesa: no display, no GPU) through the
// configured intrinsics from where the camera is: the flange's pose now times X_FlangeCamera
// (times a mount error, for calibration tests). The pinhole model is OpenCV's (fx, fy, cx, cy
// and k1 k2 p1 p2 k3 distortion, pixel centres at integer coordinates): an ideal image is
// rendered with square pixels and every output pixel is sampled from where its distorted ray
// falls, so a point projects where the configured intrinsics say.
//
// Image formation: the rendered brightness stands for the scene's radiance at the reference
// exposure (the configuration's default, 10 ms) and 0 dB gain. The exposure scales the
// collected charge up to the full well; shot noise and read noise are added; the gain scales
// the signal to 8 bits, clipping at 255. The noise is drawn from the seed and the frame number,
// so the same seed gives the same images. Pellets are matte black and the boat bare metal, as
// they are: no colours to help perception.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/camera.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/twin/cell_world.hpp>

namespace binpick::twin {

struct CameraOptions {
  std::chrono::microseconds reference_exposure{10000};  // the exposure the lighting is set for
  double full_well_electrons = 10500.0;                 // charge at 255 with 0 dB gain
  double read_noise_electrons = 7.0;                    // 1 sigma
  bool noise = true;                                    // off: the ideal image (tests of geometry)
  double light_scale = 1.0;  // the cell's lights (the scene's headlight at the lens and the
                             // lamp above the boat), relative to the model's
  std::uint64_t seed = 1;
  // The camera as mounted, against the configured X_FlangeCamera (X_Configured_True).
  hw::Pose mount_error = hw::Pose::Identity();
  /// Small bright spheres drawn into the picture where nothing else is (calibration targets, and
  /// tests that need a point of known position): centre in the base frame, radius, m.
  struct Marker {
    Eigen::Vector3d p_Base = Eigen::Vector3d::Zero();
    double radius_m = 0.001;
  };
  std::vector<Marker> markers;
};

/// Threading: as hw::Camera, all calls from one thread; Grab() reads the world, so call it while
/// the robot stands (the cell images from the camera home pose), not during an Execute() on
/// another thread.
class SimulatedCamera final : public hw::Camera {
 public:
  /// Images `world` from where its arm's flange is at each Grab(). The world must outlive the
  /// camera.
  SimulatedCamera(const hw::CellConfig& config, const CellWorld& world, CameraOptions options = {});
  ~SimulatedCamera() override;

  /// Renders the frame now (simulated time does not pass: the exposure is an instant of the
  /// twin). The timeout is not needed: rendering always completes.
  hw::Image Grab(std::chrono::milliseconds timeout) override;
  void SetExposure(std::chrono::microseconds exposure) override;
  void SetGain(double gain_db) override;
  hw::CameraInfo Info() const override;

  /// Where the camera's optical frame is now (flange pose, mount, mount error).
  hw::Pose X_BaseCamera() const;
  /// The camera's true pose on the flange (configured times the mount error).
  const hw::Pose& X_FlangeCameraTrue() const { return X_FlangeCamera_; }
  /// Where a point in the camera frame projects (pixel centres at integers), through the
  /// configured intrinsics and distortion.
  Eigen::Vector2d Project(const Eigen::Vector3d& p_Camera) const;

 protected:
  void OnConfigure() override;
  void OnActivate() override {}
  void OnDeactivate() override {}
  void OnCleanup() override;

 private:
  struct Impl;
  hw::CellConfig config_;
  const CellWorld& world_;
  CameraOptions options_;
  hw::Pose X_FlangeCamera_;
  std::chrono::microseconds exposure_;
  double gain_db_;
  std::uint64_t frames_ = 0;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::twin

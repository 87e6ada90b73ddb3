// The twin's camera against known answers: points of known position land on the pixels the
// intrinsics predict, exposure and gain scale the image as a sensor's do, the noise is the
// configured noise and repeats with the seed, and pellets are black on the metal boat.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_camera.hpp>

#include "test_config.hpp"

namespace binpick::twin {
namespace {

using std::chrono::milliseconds;

using test::Config;

// The arm at the camera home pose, as the robot puts it before an image.
void ToCameraHome(CellWorld& world, const hw::CellConfig& config) {
  const hw::Kr5Kinematics kr5(config.calibration.X_FlangeTcp);
  const hw::IkResult ik = kr5.Inverse(config.robot.X_BaseTcp_camera_home, config.robot.home);
  ASSERT_TRUE(ik.Reachable()) << ik.reason;
  world.SetArmJoints(ik.solutions[*ik.nearest].q);
}

double MeanIn(const hw::Image& image, int u0, int v0, int half) {
  double sum = 0.0;
  int n = 0;
  for (int v = v0 - half; v <= v0 + half; ++v) {
    for (int u = u0 - half; u <= u0 + half; ++u) {
      sum += image.At(u, v);
      ++n;
    }
  }
  return sum / n;
}

TEST(SimulatedCamera, KnownPointsLandWhereTheIntrinsicsSay) {
  hw::CellConfig config = Config();
  // Intrinsics as a calibration gives them: unequal focal lengths, the principal point off the
  // centre, some lens distortion.
  hw::CameraIntrinsics& k = config.camera.intrinsics;
  k.fx_px = 1792.0;
  k.fy_px = 1806.0;
  k.cx_px = 655.3;
  k.cy_px = 498.7;
  k.distortion = {-0.08, 0.02, 0.0005, -0.0003, 0.0};
  CellWorld world(config, {});
  ToCameraHome(world, config);
  CameraOptions options;
  options.noise = false;
  options.light_scale = 0.3;  // a dark boat, bright markers
  // A grid of points 20 mm above the boat floor, clear of its walls.
  for (int i = -2; i <= 2; ++i) {
    for (int j = -2; j <= 2; ++j) {
      options.markers.push_back(
          {config.boat.X_BaseBoat * Eigen::Vector3d(0.06 * i, 0.045 * j, 0.02), 0.0015});
    }
  }
  SimulatedCamera camera(config, world, options);
  camera.Configure();
  camera.Activate();
  const hw::Image image = camera.Grab(milliseconds(1000));
  ASSERT_EQ(image.width, 1280);
  ASSERT_EQ(image.height, 1024);
  const hw::Pose X_CameraBase = camera.X_BaseCamera().inverse();
  double worst_px = 0.0;
  int seen = 0;
  for (const CameraOptions::Marker& marker : options.markers) {
    const Eigen::Vector2d predicted = camera.Project(X_CameraBase * marker.p_Base);
    const int pu = static_cast<int>(std::lround(predicted.x()));
    const int pv = static_cast<int>(std::lround(predicted.y()));
    constexpr int kHalf = 12;
    ASSERT_TRUE(pu > kHalf && pv > kHalf && pu < image.width - kHalf && pv < image.height - kHalf)
        << predicted.transpose();
    // Intensity-weighted centroid of what stands out of the window's border.
    std::vector<int> border;
    for (int t = -kHalf; t <= kHalf; ++t) {
      border.push_back(image.At(pu + t, pv - kHalf));
      border.push_back(image.At(pu + t, pv + kHalf));
      border.push_back(image.At(pu - kHalf, pv + t));
      border.push_back(image.At(pu + kHalf, pv + t));
    }
    std::nth_element(border.begin(), border.begin() + border.size() / 2, border.end());
    const double background = border[border.size() / 2];
    double w_sum = 0.0;
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (int v = pv - kHalf + 1; v < pv + kHalf; ++v) {
      for (int u = pu - kHalf + 1; u < pu + kHalf; ++u) {
        const double w = std::max(0.0, image.At(u, v) - background - 20.0);
        w_sum += w;
        c += w * Eigen::Vector2d(u, v);
      }
    }
    ASSERT_GT(w_sum, 1000.0) << "no marker near " << predicted.transpose();
    c /= w_sum;
    worst_px = std::max(worst_px, (c - predicted).norm());
    ++seen;
  }
  std::printf("%d markers: worst distance from the predicted pixel %.3f px\n", seen, worst_px);
  EXPECT_EQ(seen, 25);
  EXPECT_LT(worst_px, 0.5);
}

TEST(SimulatedCamera, ExposureAndGainScaleTheSignal) {
  CellWorld world(Config(), {});
  ToCameraHome(world, Config());
  CameraOptions options;
  options.noise = false;
  options.light_scale = 0.4;
  SimulatedCamera camera(Config(), world, options);
  camera.Configure();
  camera.Activate();
  const int cu = 640;
  const int cv = 512;  // the boat floor's middle
  camera.SetExposure(std::chrono::microseconds(4000));
  const double base = MeanIn(camera.Grab(milliseconds(1000)), cu, cv, 20);
  camera.SetExposure(std::chrono::microseconds(8000));
  const double longer = MeanIn(camera.Grab(milliseconds(1000)), cu, cv, 20);
  camera.SetExposure(std::chrono::microseconds(4000));
  camera.SetGain(20.0 * std::log10(2.0));
  const double gained = MeanIn(camera.Grab(milliseconds(1000)), cu, cv, 20);
  std::printf("floor: %.1f at 4 ms, %.1f at 8 ms, %.1f at 4 ms +6 dB\n", base, longer, gained);
  ASSERT_GT(base, 20.0);
  ASSERT_LT(longer, 250.0);
  EXPECT_NEAR(longer / base, 2.0, 0.03);
  EXPECT_NEAR(gained / base, 2.0, 0.03);
  // Far too long an exposure saturates.
  camera.SetExposure(std::chrono::microseconds(400000));
  EXPECT_EQ(MeanIn(camera.Grab(milliseconds(1000)), cu, cv, 20), 255.0);
  EXPECT_THROW(camera.SetExposure(std::chrono::microseconds(5)), DeviceError);
  EXPECT_THROW(camera.SetGain(30.0), DeviceError);
}

TEST(SimulatedCamera, NoiseIsTheSensorsAndRepeatsWithTheSeed) {
  CellWorld world(Config(), {});
  ToCameraHome(world, Config());
  CameraOptions options;
  options.light_scale = 0.5;
  options.seed = 3;
  SimulatedCamera a(Config(), world, options);
  SimulatedCamera b(Config(), world, options);
  for (SimulatedCamera* c : {&a, &b}) {
    c->Configure();
    c->Activate();
  }
  const hw::Image a1 = a.Grab(milliseconds(1000));
  const hw::Image a2 = a.Grab(milliseconds(1000));
  const hw::Image b1 = b.Grab(milliseconds(1000));
  EXPECT_EQ(a1.pixels, b1.pixels) << "same seed, same frame: the same image";
  ASSERT_NE(a1.pixels, a2.pixels) << "the next frame has its own noise";
  // Two frames of the same scene: their difference is noise alone, sqrt(2) times one frame's.
  double sum = 0.0;
  double sum2 = 0.0;
  double mean = 0.0;
  int n = 0;
  for (int v = 462; v < 562; ++v) {
    for (int u = 590; u < 690; ++u) {
      const double d = static_cast<double>(a1.At(u, v)) - a2.At(u, v);
      sum += d;
      sum2 += d * d;
      mean += a1.At(u, v);
      ++n;
    }
  }
  mean /= n;
  const double sigma = std::sqrt((sum2 - sum * sum / n) / (n - 1)) / std::sqrt(2.0);
  // Shot and read noise of the charge behind this grey level, in 8-bit steps.
  const double well = options.full_well_electrons;
  const double electrons = mean / 255.0 * well;
  const double expected =
      std::sqrt(electrons + options.read_noise_electrons * options.read_noise_electrons) / well *
      255.0;
  std::printf("floor at %.1f: noise %.3f (expected %.3f plus rounding)\n", mean, sigma, expected);
  EXPECT_NEAR(sigma, std::sqrt(expected * expected + 1.0 / 12.0), 0.15 * expected);
}

TEST(SimulatedCamera, PelletsAreBlackOnTheMetalBoat) {
  const double h = Config().pellet.length_m;
  const hw::Pose X_BasePellet =
      Config().boat.X_BaseBoat * hw::FromKuka({30, -20, h / 2 * 1e3, 0, 0, 0});
  CellWorld world(Config(), {X_BasePellet});
  ToCameraHome(world, Config());
  SimulatedCamera camera(Config(), world);
  camera.Configure();
  camera.Activate();
  const hw::Image image = camera.Grab(milliseconds(1000));
  const hw::Pose X_CameraBase = camera.X_BaseCamera().inverse();
  const Eigen::Vector2d top =
      camera.Project(X_CameraBase * (X_BasePellet * Eigen::Vector3d(0, 0, h / 2)));
  const Eigen::Vector2d floor = camera.Project(
      X_CameraBase * (Config().boat.X_BaseBoat * Eigen::Vector3d(-0.03, -0.02, 0.0)));
  const double pellet_level =
      MeanIn(image, static_cast<int>(top.x()), static_cast<int>(top.y()), 3);
  const double floor_level =
      MeanIn(image, static_cast<int>(floor.x()), static_cast<int>(floor.y()), 3);
  std::printf("pellet top %.1f, boat floor %.1f\n", pellet_level, floor_level);
  EXPECT_LT(pellet_level, 0.25 * floor_level);
  EXPECT_GT(floor_level, 60.0);
}

TEST(SimulatedCamera, GrabNeedsAnActiveCamera) {
  CellWorld world(Config(), {});
  SimulatedCamera camera(Config(), world);
  EXPECT_THROW(camera.Grab(milliseconds(100)), LifecycleError);
  camera.Configure();
  EXPECT_THROW(camera.Grab(milliseconds(100)), LifecycleError);
  EXPECT_EQ(camera.Info().width, 1280);
  EXPECT_EQ(camera.Info().height, 1024);
}

}  // namespace
}  // namespace binpick::twin

// The camera's share of the pick cycle on synthetic images with known answers: projection and
// back-projection, what changed between two images, and the tube's mouth.
#include <cmath>
#include <cstdint>

#include <gtest/gtest.h>

#include <binpick/hw/errors.hpp>
#include <binpick/perception/image.hpp>

#include "test_config.hpp"

namespace binpick::perception {
namespace {

using binpick::test::Config;

hw::Image Blank(int w, int h, std::uint8_t grey) {
  hw::Image im;
  im.width = w;
  im.height = h;
  im.pixels.assign(static_cast<std::size_t>(w * h), grey);
  return im;
}

void Disc(hw::Image& im, double cx, double cy, double r, std::uint8_t grey) {
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x)
      if (std::hypot(x - cx, y - cy) <= r)
        im.pixels[static_cast<std::size_t>(y * im.width + x)] = grey;
}

// A camera 200 mm above the tube's nominal mouth, looking down.
CameraModel AboveTheTube(const hw::CellConfig& cfg, double k1) {
  CameraModel m;
  m.intrinsics = cfg.camera.intrinsics;
  m.intrinsics.distortion = {k1, 0, 0, 0, 0};
  const Eigen::Matrix3d down = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  m.X_BaseCamera =
      hw::MakePose(cfg.tube.X_BaseTube.translation() + Eigen::Vector3d(0, 0, 0.2), down);
  return m;
}

// What the camera sees of a tube whose mouth is at `mouth`: the dark bore (6.5 mm), the bright
// rim (3 mm wall), a mid-grey floor far below; plus a deterministic ripple for noise.
hw::Image TubeImage(const hw::CellConfig& cfg, const CameraModel& camera,
                    const Eigen::Vector3d& mouth) {
  hw::Image im = Blank(cfg.camera.intrinsics.width_px, cfg.camera.intrinsics.height_px, 0);
  const double r = cfg.tube.inner_diameter_m / 2;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 0; x < im.width; ++x) {
      const std::optional<Eigen::Vector3d> p = camera.OnPlane(Eigen::Vector2d(x, y), mouth.z());
      const double d = p ? (p->head<2>() - mouth.head<2>()).norm() : 1.0;
      const int base = d < r ? 30 : d < r + 0.003 ? 200 : 110;
      const int ripple = static_cast<int>((x * 7 + y * 13) % 9) - 4;
      im.pixels[static_cast<std::size_t>(y * im.width + x)] =
          static_cast<std::uint8_t>(base + ripple);
    }
  }
  return im;
}

TEST(CameraModel, APointProjectsAndComesBackThroughTheDistortion) {
  const hw::CellConfig cfg = Config();
  const CameraModel camera = AboveTheTube(cfg, -0.12);
  const Eigen::Vector3d p = cfg.tube.X_BaseTube.translation() + Eigen::Vector3d(0.031, -0.022, 0);
  const std::optional<Eigen::Vector2d> px = camera.Project(p);
  ASSERT_TRUE(px.has_value());
  const std::optional<Eigen::Vector3d> back = camera.OnPlane(*px, p.z());
  ASSERT_TRUE(back.has_value());
  EXPECT_LT((*back - p).norm(), 1e-7);
  // Behind the camera: no pixel.
  EXPECT_FALSE(camera.Project(p + Eigen::Vector3d(0, 0, 0.5)).has_value());
}

TEST(CameraModel, EveryPixelsRayProjectsBackOntoItEvenInTheCornersOfAStrongLens) {
  // A wide lens's barrel distortion: OpenCV's default undistortion (5 fixed-point steps) is not
  // done by the corners.
  const hw::CellConfig cfg = Config();
  CameraModel camera = AboveTheTube(cfg, 0.0);
  camera.intrinsics.distortion = {-0.35, 0.15, 0.001, -0.001, 0.0};
  const double w = camera.intrinsics.width_px - 1;
  const double h = camera.intrinsics.height_px - 1;
  double worst_px = 0.0;
  for (const Eigen::Vector2d& px :
       {Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0), Eigen::Vector2d(0, h), Eigen::Vector2d(w, h),
        Eigen::Vector2d(w / 2, 0), Eigen::Vector2d(w / 2, h / 2)}) {
    const Eigen::Vector3d p = camera.X_BaseCamera.translation() + 0.3 * camera.Ray(px);
    const std::optional<Eigen::Vector2d> back = camera.Project(p);
    ASSERT_TRUE(back.has_value());
    worst_px = std::max(worst_px, (*back - px).norm());
  }
  EXPECT_LT(worst_px, 1e-3);
}

TEST(ImageChange, FindsWhereADarkDiscLeftAndWhereItWent) {
  hw::Image before = Blank(200, 160, 180);
  hw::Image after = before;
  Disc(before, 50, 50, 10, 20);
  Disc(after, 130, 90, 10, 20);
  const ImageChange c = CompareImages(before, after);
  ASSERT_EQ(c.regions.size(), 2u);
  for (const ChangedRegion& r : c.regions) {
    const bool left = (r.centroid_px - Eigen::Vector2d(50, 50)).norm() < 1.5;
    const bool went = (r.centroid_px - Eigen::Vector2d(130, 90)).norm() < 1.5;
    EXPECT_TRUE(left || went) << r.centroid_px.transpose();
  }
  EXPECT_TRUE(c.Near({50, 50}, 3));
  EXPECT_TRUE(c.Near({130, 90}, 3));
  EXPECT_FALSE(c.Near({20, 140}, 10));
  // Both discs, a little grown by the smoothing (noise suppression) but not more.
  EXPECT_GE(c.changed_px, 2 * M_PI * 100);
  EXPECT_LE(c.changed_px, 2 * M_PI * 13 * 13);
}

TEST(ImageChange, NoiseBelowTheThresholdIsNoChange) {
  hw::Image a = Blank(120, 100, 100);
  hw::Image b = a;
  for (std::size_t i = 0; i < b.pixels.size(); ++i)
    b.pixels[i] = static_cast<std::uint8_t>(100 + static_cast<int>((i * 2654435761u) % 9) - 4);
  const ImageChange c = CompareImages(a, b);
  EXPECT_TRUE(c.regions.empty());
  EXPECT_EQ(c.changed_px, 0);
}

TEST(ImageChange, ImagesOfDifferentSizesAreRefusedWithTheirSizes) {
  try {
    CompareImages(Blank(100, 80, 0), Blank(80, 100, 0));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("100 x 80"), std::string::npos) << e.what();
  }
  EXPECT_THROW(CompareImages(hw::Image{}, Blank(10, 10, 0)), Error);
}

TEST(TubeMouth, IsFoundWithinATwentiethOfAMillimetreWhereverItIsInItsUncertainty) {
  const hw::CellConfig cfg = Config();
  const CameraModel camera = AboveTheTube(cfg, -0.05);
  for (const Eigen::Vector2d& offset :
       {Eigen::Vector2d(0.003, -0.004), Eigen::Vector2d(-0.007, 0.006),
        Eigen::Vector2d(0.0, 0.0)}) {
    const Eigen::Vector3d mouth =
        cfg.tube.X_BaseTube.translation() + Eigen::Vector3d(offset.x(), offset.y(), 0);
    const TubeMouth m = LocateTubeMouth(TubeImage(cfg, camera, mouth), camera, cfg.tube);
    ASSERT_TRUE(m.found) << m.why_not;
    EXPECT_LT((m.centre_Base - mouth).norm(), 5e-5) << (m.centre_Base - mouth).transpose() * 1e3;
    EXPECT_NEAR(m.radius_m, cfg.tube.inner_diameter_m / 2, 5e-5);
    EXPECT_NEAR(m.offset_m, offset.norm(), 5e-5);
    EXPECT_GE(m.edge_points, 170);
  }
}

TEST(TubeMouth, NotThereSaysWhy) {
  const hw::CellConfig cfg = Config();
  const CameraModel camera = AboveTheTube(cfg, 0.0);
  const TubeMouth blank = LocateTubeMouth(Blank(1280, 1024, 110), camera, cfg.tube);
  EXPECT_FALSE(blank.found);
  EXPECT_FALSE(blank.why_not.empty());
  // A tube 30 mm from where it should be, beyond the 10 mm it may be off.
  const Eigen::Vector3d far = cfg.tube.X_BaseTube.translation() + Eigen::Vector3d(0.03, 0, 0);
  const TubeMouth off = LocateTubeMouth(TubeImage(cfg, camera, far), camera, cfg.tube);
  EXPECT_FALSE(off.found);
  EXPECT_FALSE(off.why_not.empty());
  // An image that is not one.
  hw::Image broken = Blank(10, 10, 0);
  broken.pixels.resize(3);
  EXPECT_FALSE(LocateTubeMouth(broken, camera, cfg.tube).found);
}

}  // namespace
}  // namespace binpick::perception

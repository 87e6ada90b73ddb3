// 2D/3D fusion on synthetic images with known pellets: a camera above a single pellet, the image
// ray traced (dark pellet faces on a bright floor), detections placed off the truth as the scan
// might place them.
#include <cmath>
#include <optional>

#include <gtest/gtest.h>

#include <binpick/hw/camera.hpp>
#include <binpick/perception/fusion.hpp>
#include <binpick/perception/image.hpp>

namespace binpick::perception {
namespace {

constexpr double kR = 0.006;      // pellet radius, m
constexpr double kL = 0.014;      // and length
constexpr double kFloor = 0.100;  // z of the floor, m

CameraModel Camera() {
  CameraModel c;
  c.intrinsics = hw::CameraIntrinsics{};  // 1280 x 1024, f 1800, centred
  c.X_BaseCamera = hw::Pose::Identity();
  // Looking down from 340 mm above the floor, a little to the side of the pellet.
  c.X_BaseCamera.linear() << 0, -1, 0, -1, 0, 0, 0, 0, -1;
  c.X_BaseCamera.translation() = Eigen::Vector3d(0.765, 0.012, kFloor + 0.34);
  return c;
}

// The first hit of a ray with a finite cylinder (centre c, unit axis a): distance and which face
// (0 side, 1 an end), or nothing.
std::optional<std::pair<double, int>> HitCylinder(const Eigen::Vector3d& o,
                                                  const Eigen::Vector3d& d,
                                                  const Eigen::Vector3d& c,
                                                  const Eigen::Vector3d& a) {
  std::optional<std::pair<double, int>> best;
  const Eigen::Vector3d w = o - c;
  const Eigen::Vector3d dp = d - d.dot(a) * a;
  const Eigen::Vector3d wp = w - w.dot(a) * a;
  const double A = dp.squaredNorm(), B = 2 * dp.dot(wp), C = wp.squaredNorm() - kR * kR;
  const double disc = B * B - 4 * A * C;
  if (A > 1e-12 && disc >= 0) {
    const double t = (-B - std::sqrt(disc)) / (2 * A);
    if (t > 0 && std::abs((w + t * d).dot(a)) <= kL / 2) best = std::make_pair(t, 0);
  }
  for (const double s : {-1.0, 1.0}) {
    const double dn = d.dot(a);
    if (std::abs(dn) < 1e-12) continue;
    const double t = (s * kL / 2 - w.dot(a)) / dn;
    const Eigen::Vector3d p = w + t * d;
    if (t > 0 && (p - p.dot(a) * a).norm() <= kR && (!best || t < best->first))
      best = std::make_pair(t, 1);
  }
  return best;
}

hw::Image Render(const CameraModel& camera, const Eigen::Vector3d& centre,
                 const Eigen::Vector3d& axis) {
  hw::Image image;
  image.width = camera.intrinsics.width_px;
  image.height = camera.intrinsics.height_px;
  image.pixels.assign(static_cast<std::size_t>(image.width) * image.height, 170);
  const Eigen::Vector3d o = camera.X_BaseCamera.translation();
  const std::optional<Eigen::Vector2d> at = camera.Project(centre);
  for (int y = static_cast<int>(at->y()) - 80; y < static_cast<int>(at->y()) + 80; ++y) {
    for (int x = static_cast<int>(at->x()) - 80; x < static_cast<int>(at->x()) + 80; ++x) {
      // 4 x 4 samples a pixel: edges as a lens blurs them.
      int sum = 0;
      for (int sy = 0; sy < 4; ++sy) {
        for (int sx = 0; sx < 4; ++sx) {
          const Eigen::Vector2d px(x - 0.375 + 0.25 * sx, y - 0.375 + 0.25 * sy);
          const auto hit = HitCylinder(o, camera.Ray(px), centre, axis);
          sum += !hit ? 170 : hit->second == 1 ? 60 : 25;
        }
      }
      image.pixels[static_cast<std::size_t>(y) * image.width + x] =
          static_cast<std::uint8_t>(sum / 16);
    }
  }
  return image;
}

Detection Detected(const Eigen::Vector3d& centre, const Eigen::Vector3d& axis,
                   PelletPosture posture, double coverage) {
  Detection d;
  d.centre_Base = centre;
  d.axis_Base = axis;
  d.posture = posture;
  d.coverage = coverage;
  d.grasp_Base = centre + kL / 2 * axis;
  return d;
}

hw::PelletConfig Pellet() {
  hw::PelletConfig p;
  p.diameter_m = 2 * kR;
  p.length_m = kL;
  return p;
}

TEST(Fusion, AStandingPelletsEndCircleMovesAPartlySeenDetectionTowardsTheTruth) {
  const CameraModel camera = Camera();
  const Eigen::Vector3d truth(0.75, 0.0, kFloor + kL / 2);
  const hw::Image image = Render(camera, truth, Eigen::Vector3d::UnitZ());
  DetectResult scan;
  const Eigen::Vector3d off(0.0006, -0.0004, 0.0);
  scan.detections.push_back(
      Detected(truth + off, Eigen::Vector3d::UnitZ(), PelletPosture::kStanding, 0.3));
  FusionStats stats;
  std::vector<FusionOutcome> outcomes;
  const DetectResult fused = Fuse(scan, image, camera, Pellet(), {}, &stats, &outcomes);
  ASSERT_EQ(outcomes[0], FusionOutcome::kRefined);
  EXPECT_EQ(stats.circles, 1);
  const double before = off.norm();
  const double after = (fused.detections[0].centre_Base - truth).norm();
  std::printf("standing: %.3f mm off before fusion, %.3f mm after (coverage 0.3)\n", before * 1e3,
              after * 1e3);
  // The image's 70 % share of the correction: what is left is 30 % of the error and the image's
  // own error (stated: 0.1 mm).
  EXPECT_LT(after, 0.3 * before + 0.1e-3);
  // The grasp moved with the centre.
  EXPECT_NEAR((fused.detections[0].grasp_Base - fused.detections[0].centre_Base -
               kL / 2 * Eigen::Vector3d::UnitZ())
                  .norm(),
              0.0, 1e-12);
}

TEST(Fusion, ALyingPelletsBaseEdgeMovesItAlongItsAxis) {
  const CameraModel camera = Camera();
  const Eigen::Vector3d axis = Eigen::Vector3d(std::cos(0.4), std::sin(0.4), 0.0);
  const Eigen::Vector3d truth(0.75, 0.0, kFloor + kR);
  const hw::Image image = Render(camera, truth, axis);
  DetectResult scan;
  const Eigen::Vector3d off = 0.0008 * axis;  // the scan's extent along the axis cut short
  scan.detections.push_back(Detected(truth + off, axis, PelletPosture::kLying, 0.4));
  FusionStats stats;
  std::vector<FusionOutcome> outcomes;
  const DetectResult fused = Fuse(scan, image, camera, Pellet(), {}, &stats, &outcomes);
  ASSERT_EQ(outcomes[0], FusionOutcome::kRefined);
  EXPECT_EQ(stats.lines, 1);
  const double after = (fused.detections[0].centre_Base - truth).norm();
  std::printf("lying: %.3f mm off before fusion, %.3f mm after (coverage 0.4)\n", off.norm() * 1e3,
              after * 1e3);
  EXPECT_LT(after, 0.4 * off.norm() + 0.1e-3);
  // Only along the axis: across it nothing moved.
  const Eigen::Vector3d moved = fused.detections[0].centre_Base - scan.detections[0].centre_Base;
  EXPECT_NEAR((moved - moved.dot(axis) * axis).norm(), 0.0, 1e-12);
}

TEST(Fusion, AWhollySeenPatchKeepsItsThreeDimensionalEstimate) {
  const CameraModel camera = Camera();
  const Eigen::Vector3d truth(0.75, 0.0, kFloor + kL / 2);
  const hw::Image image = Render(camera, truth, Eigen::Vector3d::UnitZ());
  DetectResult scan;
  scan.detections.push_back(Detected(truth + Eigen::Vector3d(0.0005, 0, 0),
                                     Eigen::Vector3d::UnitZ(), PelletPosture::kStanding, 1.0));
  std::vector<FusionOutcome> outcomes;
  FusionStats stats;
  DetectResult fused = Fuse(scan, image, camera, Pellet(), {}, &stats, &outcomes);
  EXPECT_EQ(outcomes[0], FusionOutcome::kComplete);
  EXPECT_EQ(stats.complete, 1);
  EXPECT_EQ(fused.detections[0].centre_Base, scan.detections[0].centre_Base);
  // Nearly whole: the image's 1 % share moves it a hundredth of the way.
  scan.detections[0].coverage = 0.99;
  fused = Fuse(scan, image, camera, Pellet(), {}, &stats, &outcomes);
  ASSERT_EQ(outcomes[0], FusionOutcome::kRefined);
  const double moved = (fused.detections[0].centre_Base - scan.detections[0].centre_Base).norm();
  EXPECT_GT(moved, 0.0);
  EXPECT_LT(moved, 0.02 * 0.0005 + 1e-6);
}

TEST(Fusion, NoEdgesOrAWrongImageLeaveTheDetectionsAsTheyAre) {
  const CameraModel camera = Camera();
  DetectResult scan;
  const Eigen::Vector3d c(0.75, 0.0, kFloor + kL / 2);
  scan.detections.push_back(Detected(c, Eigen::Vector3d::UnitZ(), PelletPosture::kStanding, 0.2));
  hw::Image blank;
  blank.width = camera.intrinsics.width_px;
  blank.height = camera.intrinsics.height_px;
  blank.pixels.assign(static_cast<std::size_t>(blank.width) * blank.height, 128);
  std::vector<FusionOutcome> outcomes;
  DetectResult fused = Fuse(scan, blank, camera, Pellet(), {}, nullptr, &outcomes);
  EXPECT_EQ(outcomes[0], FusionOutcome::kNoEdge);
  EXPECT_EQ(fused.detections[0].centre_Base, c);
  hw::Image small;
  small.width = 64;
  small.height = 64;
  small.pixels.assign(64 * 64, 0);
  fused = Fuse(scan, small, camera, Pellet(), {}, nullptr, &outcomes);
  EXPECT_EQ(outcomes[0], FusionOutcome::kNotTried);
  EXPECT_EQ(fused.detections[0].centre_Base, c);
}

TEST(Fusion, AnEdgeFurtherThanTheLimitIsNotBelieved) {
  const CameraModel camera = Camera();
  const Eigen::Vector3d truth(0.75, 0.0, kFloor + kL / 2);
  const hw::Image image = Render(camera, truth, Eigen::Vector3d::UnitZ());
  DetectResult scan;
  scan.detections.push_back(Detected(truth + Eigen::Vector3d(0.0012, 0, 0),
                                     Eigen::Vector3d::UnitZ(), PelletPosture::kStanding, 0.2));
  FusionOptions o;
  o.max_shift_m = 0.0005;
  std::vector<FusionOutcome> outcomes;
  const DetectResult fused = Fuse(scan, image, camera, Pellet(), o, nullptr, &outcomes);
  EXPECT_EQ(outcomes[0], FusionOutcome::kTooFar);
  EXPECT_EQ(fused.detections[0].centre_Base, scan.detections[0].centre_Base);
}

TEST(Fusion, RunningTotalsAddTheCountsAndWeighTheMeanShiftByTheRefined) {
  FusionStats total;
  FusionStats a;
  a.detections = 10;
  a.complete = 4;
  a.circles = 1;
  a.lines = 3;
  a.no_edge = 2;
  a.mean_shift_m = 0.4e-3;  // over 4 refined
  FusionStats b;
  b.detections = 5;
  b.lines = 1;
  b.too_far = 1;
  b.not_tried = 3;
  b.mean_shift_m = 0.9e-3;  // over 1 refined
  AddFusionStats(total, a);
  AddFusionStats(total, b);
  EXPECT_EQ(total.detections, 15);
  EXPECT_EQ(total.complete, 4);
  EXPECT_EQ(total.circles, 1);
  EXPECT_EQ(total.lines, 4);
  EXPECT_EQ(total.no_edge, 2);
  EXPECT_EQ(total.too_far, 1);
  EXPECT_EQ(total.not_tried, 3);
  EXPECT_NEAR(total.mean_shift_m, (4 * 0.4e-3 + 0.9e-3) / 5, 1e-12);
  // A run that refined nothing leaves the mean as it was.
  FusionStats none;
  none.detections = 2;
  none.complete = 2;
  AddFusionStats(total, none);
  EXPECT_NEAR(total.mean_shift_m, (4 * 0.4e-3 + 0.9e-3) / 5, 1e-12);
  EXPECT_EQ(total.detections, 17);
}

}  // namespace
}  // namespace binpick::perception

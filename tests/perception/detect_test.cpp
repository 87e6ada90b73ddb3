// Perception on synthetic scans of known pellets: each scene is sampled from straight above on
// a 0.3 mm grid (the surface each vertical ray meets first: pellets or the boat floor) with
// 10 um of depth noise, and the detections are held to stated tolerances.
#include <cmath>
#include <limits>
#include <optional>
#include <random>

#include <gtest/gtest.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/perception/detect.hpp>

#include "height_map.hpp"

namespace binpick::perception {
namespace {

hw::BoatConfig Boat() {
  hw::BoatConfig b;
  b.X_BaseBoat = hw::FromKuka({750, 0, 100, 0, 0, 0});
  return b;
}

const hw::PelletConfig kPellet;  // 12 x 14 mm

// A pellet in the boat frame: centre (mm) and axis.
struct Truth {
  Eigen::Vector3d centre_mm;
  Eigen::Vector3d axis;
};

// The first hit of a ray straight down from high above (x, y) with a pellet, or nothing.
std::optional<double> HitFromAbove(const Truth& t, double x, double y) {
  const double r = kPellet.diameter_m / 2;
  const double h = kPellet.length_m / 2;
  const Eigen::Vector3d a = t.axis.normalized();
  const Eigen::Vector3d c = t.centre_mm * 1e-3;
  const Eigen::Vector3d o(x, y, 1.0);
  const Eigen::Vector3d d(0, 0, -1);
  double best = std::numeric_limits<double>::infinity();
  // The side: |(o + s d - c) x a| = r with the hit between the ends.
  const Eigen::Vector3d w = o - c;
  const Eigen::Vector3d dp = d - d.dot(a) * a;
  const Eigen::Vector3d wp = w - w.dot(a) * a;
  const double A = dp.squaredNorm();
  const double B = 2 * dp.dot(wp);
  const double C = wp.squaredNorm() - r * r;
  const double disc = B * B - 4 * A * C;
  if (A > 1e-12 && disc >= 0) {
    const double s = (-B - std::sqrt(disc)) / (2 * A);
    if (s > 0 && std::abs((w + s * d).dot(a)) <= h) best = std::min(best, s);
  }
  // The ends.
  if (std::abs(d.dot(a)) > 1e-12) {
    for (const double end : {h, -h}) {
      const double s = (end - w.dot(a)) / d.dot(a);
      const Eigen::Vector3d q = w + s * d;
      if (s > 0 && (q - q.dot(a) * a).norm() <= r) best = std::min(best, s);
    }
  }
  if (!std::isfinite(best)) return std::nullopt;
  return 1.0 - best;  // the height of the hit
}

// The scan of the pellets in the boat, from above, in the base frame.
Cloud ScanFromAbove(const std::vector<Truth>& pellets, double noise_m = 10e-6) {
  const hw::BoatConfig boat = Boat();
  std::mt19937_64 rng(7);
  std::normal_distribution<double> gauss(0.0, noise_m);
  Cloud cloud;
  constexpr double kStep = 0.3e-3;
  for (double x = -0.13; x <= 0.13; x += kStep) {
    for (double y = -0.07; y <= 0.07; y += kStep) {
      double z = 0.0;  // the floor
      for (const Truth& t : pellets)
        if (const std::optional<double> hit = HitFromAbove(t, x, y)) z = std::max(z, *hit);
      cloud.points_m.push_back(
          (boat.X_BaseBoat * Eigen::Vector3d(x, y, z + gauss(rng))).cast<float>());
      cloud.intensity.push_back(100);
      cloud.profile.push_back(0);
    }
  }
  return cloud;
}

double AxisErrorDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return hw::RadToDeg(std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized())))));
}

// The detection nearest the pellet, in the boat frame (mm); fails the test when there is none.
const Detection& Nearest(const DetectResult& r, const Truth& t) {
  const Eigen::Vector3d c = Boat().X_BaseBoat * (t.centre_mm * 1e-3);
  const Detection* best = nullptr;
  for (const Detection& d : r.detections)
    if (!best || (d.centre_Base - c).norm() < (best->centre_Base - c).norm()) best = &d;
  EXPECT_NE(best, nullptr);
  return *best;
}

void ExpectFound(const DetectResult& r, const Truth& t, PelletPosture posture, double position_mm,
                 double axis_deg) {
  const Detection& d = Nearest(r, t);
  const Eigen::Vector3d c = Boat().X_BaseBoat * (t.centre_mm * 1e-3);
  EXPECT_LT((d.centre_Base - c).norm() * 1e3, position_mm)
      << "centre " << (d.centre_Base * 1e3).transpose() << " for " << (c * 1e3).transpose();
  EXPECT_LT(AxisErrorDeg(d.axis_Base, t.axis), axis_deg) << d.axis_Base.transpose();
  EXPECT_EQ(d.posture, posture) << ToString(d.posture);
}

TEST(Detect, AStandingPelletFromItsEnd) {
  const Truth t{{10, -5, 7}, {0, 0, 1}};
  const DetectResult r = Detect(ScanFromAbove({t}), Boat(), kPellet);
  ASSERT_EQ(r.detections.size(), 1u) << r.empty_reason;
  ExpectFound(r, t, PelletPosture::kStanding, 0.15, 0.5);
  const Detection& d = r.detections[0];
  // The cup goes on the top face's centre, square to it.
  EXPECT_LT((d.grasp_Base - Boat().X_BaseBoat * Eigen::Vector3d(0.010, -0.005, 0.014)).norm(),
            0.15e-3);
  EXPECT_GT(d.approach_Base.z(), 0.999);
  EXPECT_EQ(d.rank, 1);
}

TEST(Detect, ALyingPelletFromItsSide) {
  const Truth t{{-40, 20, 6}, Eigen::Vector3d(1, 0.5, 0).normalized()};
  const DetectResult r = Detect(ScanFromAbove({t}), Boat(), kPellet);
  ASSERT_EQ(r.detections.size(), 1u) << r.empty_reason;
  ExpectFound(r, t, PelletPosture::kLying, 0.3, 1.0);
  EXPECT_EQ(r.detections[0].seen, SurfaceKind::kSide);
  EXPECT_GT(r.detections[0].approach_Base.z(), 0.99);  // the top of the side
}

TEST(Detect, ASlantedPelletIsOneDetection) {
  // Tilted 40 deg, leaning on nothing (the test needs no physics), its lower rim at the floor.
  const Eigen::Vector3d axis =
      Eigen::Vector3d(std::sin(hw::DegToRad(40)), 0, std::cos(hw::DegToRad(40)));
  const double z = 7 * std::cos(hw::DegToRad(40)) + 6 * std::sin(hw::DegToRad(40));
  const Truth t{{30, 30, z}, axis};
  const DetectResult r = Detect(ScanFromAbove({t}), Boat(), kPellet);
  ASSERT_EQ(r.detections.size(), 1u) << r.empty_reason;
  ExpectFound(r, t, PelletPosture::kSlanted, 0.3, 1.0);
  EXPECT_NE(r.detections[0].seen, SurfaceKind::kSide);  // placed from its end
}

TEST(Detect, TouchingStandingPelletsStayApart) {
  const std::vector<Truth> pellets = {
      {{0, 0, 7}, {0, 0, 1}}, {{12, 0, 7}, {0, 0, 1}}, {{6, 10.4, 7}, {0, 0, 1}}};
  const DetectResult r = Detect(ScanFromAbove(pellets), Boat(), kPellet);
  ASSERT_EQ(r.detections.size(), 3u) << r.empty_reason;
  for (const Truth& t : pellets) ExpectFound(r, t, PelletPosture::kStanding, 0.2, 0.5);
}

TEST(Detect, StackedPelletsTheTopOneFirst) {
  // Two lying side by side, a third lying in the groove on top of them.
  const Eigen::Vector3d along(0, 1, 0);
  const std::vector<Truth> pellets = {{{-6.2, 0, 6}, along},
                                      {{6.2, 0, 6}, along},
                                      {{0, 0, 6 + std::sqrt(12.0 * 12.0 - 6.2 * 6.2)}, along}};
  const DetectResult r = Detect(ScanFromAbove(pellets), Boat(), kPellet);
  ASSERT_GE(r.detections.size(), 1u) << r.empty_reason;
  const Detection& first = r.detections[0];
  const Eigen::Vector3d top = Boat().X_BaseBoat * (pellets[2].centre_mm * 1e-3);
  EXPECT_LT((first.centre_Base - top).norm(), 0.3e-3) << "the top pellet is picked first";
  ExpectFound(r, pellets[2], PelletPosture::kLying, 0.3, 1.0);
  // The two below show half of their tops or more: they are found too.
  ASSERT_EQ(r.detections.size(), 3u);
  ExpectFound(r, pellets[0], PelletPosture::kLying, 0.5, 2.0);
  ExpectFound(r, pellets[1], PelletPosture::kLying, 0.5, 2.0);
}

TEST(Detect, LyingPelletsEndToEndButOffAxisAreTwo) {
  // As the last two pellets of clearing seed 8: lying end to end, their ends touching, the
  // second 2.5 mm beside the first's axis and turned 6 deg: one side region that no single
  // cylinder fits (before, "no region fitted a pellet" and the boat was not cleared).
  const Eigen::Vector3d a1(std::cos(hw::DegToRad(-10)), std::sin(hw::DegToRad(-10)), 0);
  const Eigen::Vector3d a2(std::cos(hw::DegToRad(-4)), std::sin(hw::DegToRad(-4)), 0);
  const Eigen::Vector3d across(-a1.y(), a1.x(), 0);
  const Truth first{{-100, 30, 6}, a1};
  const Truth second{first.centre_mm + 7 * a1 + 7 * a2 + 2.5 * across, a2};
  const DetectResult r = Detect(ScanFromAbove({first, second}), Boat(), kPellet);
  ASSERT_EQ(r.detections.size(), 2u) << r.empty_reason;
  // The first's end is half hidden under the second's: its axis comes out about 4 deg off.
  ExpectFound(r, first, PelletPosture::kLying, 1.0, 5.0);
  ExpectFound(r, second, PelletPosture::kLying, 1.0, 1.0);
}

TEST(Detect, BadScansGiveNothingAndSayWhy) {
  EXPECT_EQ(Detect(Cloud{}, Boat(), kPellet).empty_reason, "the scan has no points");
  // Everything outside the boat.
  Cloud outside;
  for (int i = 0; i < 1000; ++i) {
    outside.points_m.emplace_back(0.2f, 0.001f * static_cast<float>(i), 0.15f);
    outside.intensity.push_back(1);
    outside.profile.push_back(0);
  }
  const DetectResult r = Detect(outside, Boat(), kPellet);
  EXPECT_TRUE(r.detections.empty());
  EXPECT_EQ(r.empty_reason, "no point of the scan is inside the boat above its floor");
  // NaNs among good points are left out, not propagated.
  const Truth t{{10, -5, 7}, {0, 0, 1}};
  Cloud cloud = ScanFromAbove({t});
  for (std::size_t i = 0; i < cloud.Size(); i += 50)
    cloud.points_m[i] = Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN());
  const DetectResult with_nans = Detect(cloud, Boat(), kPellet);
  ASSERT_EQ(with_nans.detections.size(), 1u);
  EXPECT_TRUE(with_nans.detections[0].centre_Base.allFinite());
  // So are points with one coordinate infinite (either sign, any of the three): one on top of
  // the pellet, where a height of +inf would otherwise win its cell.
  Cloud with_infinities = ScanFromAbove({t});
  const float inf = std::numeric_limits<float>::infinity();
  for (std::size_t i = 0; i < with_infinities.Size(); i += 40) {
    Eigen::Vector3f& p = with_infinities.points_m[i];
    p[static_cast<int>((i / 40) % 3)] = (i / 120) % 2 ? inf : -inf;
  }
  with_infinities.points_m.emplace_back(0.760f, -0.005f, inf);  // above the pellet
  with_infinities.intensity.push_back(1);
  with_infinities.profile.push_back(0);
  const DetectResult r_inf = Detect(with_infinities, Boat(), kPellet);
  ASSERT_EQ(r_inf.detections.size(), 1u);
  EXPECT_TRUE(r_inf.detections[0].centre_Base.allFinite());
  EXPECT_LT((r_inf.detections[0].centre_Base - with_nans.detections[0].centre_Base).norm(), 2e-4);
  // Only the floor: nothing, with a reason.
  EXPECT_FALSE(Detect(ScanFromAbove({}), Boat(), kPellet).empty_reason.empty());
}

// The height map straight from a cloud: a flat patch 20 mm above the floor, and on its centre
// cell points with a coordinate that is not finite (+inf high, as a wild return reads). None of
// them may win a cell: the centre keeps the patch's height, and no cell holds an infinity.
TEST(HeightMap, APointThatIsNotFiniteNeverWinsACell) {
  const hw::BoatConfig boat = Boat();
  const DetectOptions o;
  Cloud cloud;
  auto add = [&](float x, float y, float z) {  // boat frame, m
    cloud.points_m.push_back((boat.X_BaseBoat * Eigen::Vector3d(x, y, z)).cast<float>());
    cloud.intensity.push_back(1);
    cloud.profile.push_back(0);
  };
  const float cell = static_cast<float>(o.cell_m);
  for (int i = -6; i <= 6; ++i)
    for (int j = -6; j <= 6; ++j)
      add((static_cast<float>(i) + 0.5f) * cell, (static_cast<float>(j) + 0.5f) * cell, 0.020f);
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Eigen::Vector3f centre_Base =
      (boat.X_BaseBoat * Eigen::Vector3d(0.5 * o.cell_m, 0.5 * o.cell_m, 0.0)).cast<float>();
  for (const Eigen::Vector3f& wild :
       {Eigen::Vector3f(centre_Base.x(), centre_Base.y(), inf),
        Eigen::Vector3f(inf, centre_Base.y(), 0.2f), Eigen::Vector3f(centre_Base.x(), -inf, 0.2f),
        Eigen::Vector3f(centre_Base.x(), centre_Base.y(), nan)}) {
    cloud.points_m.push_back(wild);
    cloud.intensity.push_back(1);
    cloud.profile.push_back(0);
  }
  const internal::HeightMap m = internal::MakeHeightMap(cloud, boat, o);
  const int u = static_cast<int>(std::floor((0.5 * o.cell_m - m.x0) / m.cell));
  const int v = static_cast<int>(std::floor((0.5 * o.cell_m - m.y0) / m.cell));
  ASSERT_TRUE(m.Inside(u, v));
  EXPECT_NEAR(m.z[m.Index(u, v)], 0.020f, 1e-6f);
  int filled = 0;
  for (const float z : m.z) {
    EXPECT_FALSE(std::isinf(z));
    filled += std::isnan(z) ? 0 : 1;
  }
  EXPECT_GE(filled, 11 * 11);  // the patch (its border cells may go as outliers' neighbours)
}

}  // namespace
}  // namespace binpick::perception

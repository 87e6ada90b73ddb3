#include <gtest/gtest.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/pose_history.hpp>

namespace binpick::hw {
namespace {

using std::chrono::milliseconds;

// A TCP moving along x at 50 mm/s while turning about z at 10 deg/s, sampled every 12 ms.
Pose Truth(double t_s) { return FromKuka({50.0 * t_s, 0, 400, 10.0 * t_s, 0, 180}); }

PoseHistory Sampled(int samples, std::size_t capacity = 0) {
  PoseHistory h(capacity, milliseconds(50));
  for (int i = 0; i < samples; ++i) h.Append(milliseconds(12 * i), Truth(0.012 * i));
  return h;
}

TEST(PoseHistory, InterpolatesBetweenSamples) {
  const PoseHistory h = Sampled(100);
  for (const double t_s : {0.0, 0.005, 0.012, 0.5003, 1.1, 1.188}) {
    const Pose X = h.At(FromSeconds(t_s));
    // Linear motion and constant turning rate: interpolation is exact up to rounding.
    EXPECT_LT((X.translation() - Truth(t_s).translation()).norm(), 1e-12) << t_s;
    EXPECT_LT(RotationAngleBetween(X.linear(), Truth(t_s).linear()), 1e-9) << t_s;
  }
}

TEST(PoseHistory, OutsideTheSpanIsAClearError) {
  const PoseHistory h = Sampled(10);  // 0 .. 108 ms
  EXPECT_THROW(h.At(milliseconds(-1)), PoseHistoryError);
  try {
    h.At(milliseconds(200));
    FAIL() << "no exception";
  } catch (const PoseHistoryError& e) {
    EXPECT_NE(std::string(e.what()).find("0.200000 s, outside the recorded span [0.000000 s, "
                                         "0.108000 s]"),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(h.TryAt(milliseconds(109)).has_value());
  EXPECT_TRUE(h.TryAt(milliseconds(108)).has_value());
  EXPECT_THROW(PoseHistory().At(milliseconds(0)), PoseHistoryError);
}

TEST(PoseHistory, GapsAreNotInterpolatedAcross) {
  PoseHistory h(0, milliseconds(30));
  h.Append(milliseconds(0), Truth(0));
  h.Append(milliseconds(12), Truth(0.012));
  h.Append(milliseconds(100), Truth(0.1));  // 88 ms without a pose: the stream stalled
  EXPECT_NO_THROW(h.At(milliseconds(6)));
  EXPECT_NO_THROW(h.At(milliseconds(100)));  // exactly on a sample
  try {
    h.At(milliseconds(50));
    FAIL() << "no exception";
  } catch (const PoseHistoryError& e) {
    EXPECT_NE(std::string(e.what()).find("gap"), std::string::npos) << e.what();
  }
}

TEST(PoseHistory, RejectsOutOfOrderSamples) {
  PoseHistory h;
  h.Append(milliseconds(24), Truth(0));
  EXPECT_THROW(h.Append(milliseconds(12), Truth(0)), PoseHistoryError);
  EXPECT_THROW(h.Append(milliseconds(24), Truth(0)), PoseHistoryError);
  EXPECT_EQ(h.Size(), 1u);
}

TEST(PoseHistory, BoundedCapacityDropsTheOldest) {
  const PoseHistory h = Sampled(100, 10);
  EXPECT_EQ(h.Size(), 10u);
  EXPECT_EQ(h.Begin(), milliseconds(12 * 90));
  EXPECT_EQ(h.End(), milliseconds(12 * 99));
  EXPECT_THROW(h.At(milliseconds(12 * 89)), PoseHistoryError);
}

TEST(PoseHistory, BetweenKeepsTheSamplesInTheWindow) {
  const PoseHistory h = Sampled(100);
  const PoseHistory w = h.Between(milliseconds(100), milliseconds(200));
  EXPECT_EQ(w.Begin(), milliseconds(108));
  EXPECT_EQ(w.End(), milliseconds(192));
  EXPECT_EQ(w.Size(), 8u);
  EXPECT_EQ(w.MaxGap(), h.MaxGap());
  EXPECT_THROW(PoseHistory().Begin(), PoseHistoryError);
}

}  // namespace
}  // namespace binpick::hw

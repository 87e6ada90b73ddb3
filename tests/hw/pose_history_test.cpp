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

TEST(PoseHistory, BetweenAnswersForTheWholeWindow) {
  const PoseHistory h = Sampled(100);  // 0 .. 1188 ms every 12 ms
  const PoseHistory w = h.Between(milliseconds(100), milliseconds(200));
  // 108 .. 192 lie inside; 96 and 204 bracket the ends so that At() covers [100, 200].
  EXPECT_EQ(w.Begin(), milliseconds(96));
  EXPECT_EQ(w.End(), milliseconds(204));
  EXPECT_EQ(w.Size(), 10u);
  EXPECT_EQ(w.MaxGap(), h.MaxGap());
  for (int t = 100; t <= 200; t += 5) {
    EXPECT_TRUE(w.At(milliseconds(t)).isApprox(h.At(milliseconds(t)), 1e-12)) << t;
  }
  // Exactly on samples: no extra bracket needed.
  const PoseHistory exact = h.Between(milliseconds(120), milliseconds(240));
  EXPECT_EQ(exact.Begin(), milliseconds(120));
  EXPECT_EQ(exact.End(), milliseconds(240));
  // Windows reaching past the record keep what there is.
  const PoseHistory tail = h.Between(milliseconds(1180), milliseconds(5000));
  EXPECT_EQ(tail.Begin(), milliseconds(1176));
  EXPECT_EQ(tail.End(), milliseconds(1188));
  EXPECT_TRUE(h.Between(milliseconds(200), milliseconds(100)).Empty());
  EXPECT_THROW(PoseHistory().Begin(), PoseHistoryError);
}

TEST(PoseHistory, RingKeepsOrderAcrossTheWrap) {
  PoseHistory h(4, milliseconds(50));
  for (int i = 0; i < 11; ++i) h.Append(milliseconds(12 * i), Truth(0.012 * i));
  ASSERT_EQ(h.Size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(h.Sample(i).stamp, milliseconds(12 * (7 + static_cast<int>(i))));
  }
  EXPECT_LT((h.At(milliseconds(90)).translation() - Truth(0.090).translation()).norm(), 1e-12);
  EXPECT_THROW(h.At(milliseconds(80)), PoseHistoryError);
}

}  // namespace
}  // namespace binpick::hw

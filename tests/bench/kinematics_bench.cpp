// How fast the kinematics are: the pick planner calls the inverse for every candidate grasp and
// tilt, and scan assembly interpolates a pose for every profile.
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include <binpick/hw/kr5.hpp>
#include <binpick/hw/pose_history.hpp>

#include "bench_util.hpp"

namespace binpick::bench {
namespace {

std::vector<hw::Joints> RandomConfigurations(std::size_t count) {
  const hw::JointLimits limits = hw::JointLimits::Kr5Arc();
  std::mt19937_64 rng(1);
  std::vector<hw::Joints> out(count);
  for (hw::Joints& q : out) {
    for (int i = 0; i < hw::kNumJoints; ++i) {
      q[i] = std::uniform_real_distribution<double>(limits.min[i], limits.max[i])(rng);
    }
  }
  return out;
}

const hw::Kr5Kinematics& Kinematics() {
  static const hw::Kr5Kinematics kr5(hw::FromKuka({0, 0, 180, 90, 0, 0}));
  return kr5;
}

// Baseline: one forward kinematics evaluation.
void BM_Forward(benchmark::State& state) {
  const auto qs = RandomConfigurations(1024);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(Kinematics().Forward(qs[i++ & 1023]));
  }
}
BENCHMARK(BM_Forward);

// Every in-limit solution with the nearest chosen.
void BM_Inverse(benchmark::State& state) {
  std::vector<hw::Pose> poses;
  for (const hw::Joints& q : RandomConfigurations(1024)) poses.push_back(Kinematics().Forward(q));
  const hw::Joints home = hw::JointsFromDegrees({0, -90, 90, 0, 90, 0});
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(Kinematics().Inverse(poses[i++ & 1023], home));
  }
}
BENCHMARK(BM_Inverse);

// Pose at a profile's timestamp in a 30 s history at 12 ms (2500 samples).
void BM_PoseHistoryAt(benchmark::State& state) {
  hw::PoseHistory history;
  for (int k = 0; k < 2500; ++k) {
    history.Append(std::chrono::milliseconds(12 * k),
                   hw::FromKuka({0.02 * k, 0, 400, 0.01 * k, 0, 180}));
  }
  std::mt19937_64 rng(2);
  std::uniform_int_distribution<std::int64_t> t_us(0, 12 * 2499 * 1000);
  std::vector<hw::Timestamp> stamps(1024);
  for (auto& t : stamps) t = std::chrono::microseconds(t_us(rng));
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(history.At(stamps[i++ & 1023]));
  }
}
BENCHMARK(BM_PoseHistoryAt);

const RatioOf kInverseVsForward("BM_Inverse", "BM_Forward");
const RatioOf kPoseAtVsForward("BM_PoseHistoryAt", "BM_Forward");

}  // namespace
}  // namespace binpick::bench

// Perception's speed (issue target: one full 1,000 x 1,280 scan to ranked hypotheses in 100 ms
// or less, and at least 10x faster than a straightforward PCL pipeline on the same scan, both
// measured here). The scan: 1,000 profiles of the twin's scanner over the 100-pellet pile, the
// line across the boat, 0.27 mm apart along it, with their poses.
#include <random>

#include <benchmark/benchmark.h>

#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_scanner.hpp>

#include "bench_util.hpp"
#include "pcl_baseline.hpp"
#include "test_config.hpp"

namespace binpick::bench {
namespace {

using test::Config;

struct Scan {
  std::vector<hw::Profile> profiles;
  hw::PoseHistory poses{0, std::chrono::milliseconds(100)};
};

const Scan& TheScan() {
  static const Scan scan = [] {
    twin::PileOptions options;
    options.pellets = 100;
    options.layers = 3;
    options.seed = 1;
    const twin::CellWorld world = twin::CellWorld::DropPile(Config(), options);
    const hw::ScannerModelInfo& model = hw::KnownScannerModels().front();
    const twin::LaserProfiler laser(world, twin::LaserOptions{}, 1280, model.scale_m,
                                    model.z_offset_m);
    const hw::Pose X_TcpScanner =
        Config().calibration.X_FlangeTcp.inverse() * Config().calibration.X_FlangeScanner;
    std::mt19937_64 rng(1);
    Scan s;
    for (int k = 0; k < 1000; ++k) {
      // The line (sensor x) across the boat, the sensor looking down, 117 mm above the floor.
      const hw::Pose X_BaseScanner =
          Config().boat.X_BaseBoat * hw::FromKuka({-135.0 + 0.27 * k, 0, 117, 90, 0, 180});
      hw::Profile p;
      p.stamp = hw::FromSeconds(0.01 * k);
      p.counter = static_cast<std::uint32_t>(k);
      p.points = laser.Measure(X_BaseScanner, 1e-3, rng);
      s.poses.Append(p.stamp, X_BaseScanner * X_TcpScanner.inverse());
      s.profiles.push_back(std::move(p));
    }
    return s;
  }();
  return scan;
}

void BM_PerceptionScanToHypotheses(benchmark::State& state) {
  const Scan& scan = TheScan();
  std::size_t found = 0;
  for (auto _ : state) {
    const perception::Cloud cloud =
        perception::AssembleCloud(scan.profiles, scan.poses, Config().calibration);
    const perception::DetectResult r = perception::Detect(cloud, Config().boat, Config().pellet);
    found = r.detections.size();
    benchmark::DoNotOptimize(found);
  }
  state.counters["detections"] = static_cast<double>(found);
}
BENCHMARK(BM_PerceptionScanToHypotheses)->Unit(benchmark::kMillisecond)->Iterations(5);

// The baseline segments only (no pose fitting): it is slower even so.
void BM_PclBaselineSegmentation(benchmark::State& state) {
  const Scan& scan = TheScan();
  std::size_t regions = 0;
  for (auto _ : state) {
    const perception::Cloud cloud =
        perception::AssembleCloud(scan.profiles, scan.poses, Config().calibration);
    regions = PclBaselineSegmentation(cloud);
    benchmark::DoNotOptimize(regions);
  }
  state.counters["regions"] = static_cast<double>(regions);
}
BENCHMARK(BM_PclBaselineSegmentation)->Unit(benchmark::kMillisecond)->Iterations(1);
const RatioOf kPclVsOurs("BM_PclBaselineSegmentation/iterations:1",
                         "BM_PerceptionScanToHypotheses/iterations:5");

}  // namespace
}  // namespace binpick::bench

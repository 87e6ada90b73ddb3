// How fast the twin's sensors are (issue targets: a sweep of 1,000 profiles x 1,280 points over
// a 100-pellet pile under 1 s wall, one camera frame under 150 ms), each with a baseline in the
// same process.
#include <map>
#include <random>

#include <benchmark/benchmark.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_camera.hpp>
#include <binpick/twin/sim_scanner.hpp>

#include "bench_util.hpp"
#include "test_config.hpp"

namespace binpick::bench {
namespace {

using test::Config;

const twin::CellWorld& Pile(int pellets) {
  static std::map<int, twin::CellWorld> piles;
  auto it = piles.find(pellets);
  if (it == piles.end()) {
    twin::PileOptions options;
    options.pellets = pellets;
    options.layers = 3;
    options.seed = 1;
    it = piles
             .emplace(pellets, pellets > 0 ? twin::CellWorld::DropPile(Config(), options)
                                           : twin::CellWorld(Config(), {}))
             .first;
  }
  return it->second;
}

// 1,000 profiles along the boat's centre line, the scanner 117 mm above its floor and its line
// across the boat (a lane of the sweep binpick scan makes), 1,280 points each.
void Sweep(benchmark::State& state, int pellets) {
  const twin::CellWorld& world = Pile(pellets);
  const hw::ScannerModelInfo& model = hw::KnownScannerModels().front();
  const twin::LaserProfiler laser(world, twin::LaserOptions{}, 1280, model.scale_m,
                                  model.z_offset_m);
  std::size_t valid = 0;
  for (auto _ : state) {
    std::mt19937_64 rng(1);
    valid = 0;
    for (int k = 0; k < 1000; ++k) {
      const hw::Pose X_BaseScanner =
          Config().boat.X_BaseBoat * hw::FromKuka({-135.0 + 0.27 * k, 0, 117, 90, 0, 180});
      for (const hw::ProfilePoint& p : laser.Measure(X_BaseScanner, 1e-3, rng)) valid += p.Valid();
    }
  }
  state.counters["valid_points"] = static_cast<double>(valid);
}
void BM_ScanSweep1000Profiles(benchmark::State& state) { Sweep(state, 100); }
void BM_ScanSweep1000ProfilesEmptyBoat(benchmark::State& state) { Sweep(state, 0); }
BENCHMARK(BM_ScanSweep1000Profiles)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_ScanSweep1000ProfilesEmptyBoat)->Unit(benchmark::kMillisecond)->Iterations(1);
const RatioOf kPileVsEmpty("BM_ScanSweep1000Profiles/iterations:1",
                           "BM_ScanSweep1000ProfilesEmptyBoat/iterations:1");

// One 1280 x 1024 frame from the camera home pose over the 100-pellet pile; the baseline is the
// same frame without the sensor noise (what the noise model costs).
void Frame(benchmark::State& state, bool noise) {
  twin::PileOptions options;
  options.pellets = 100;
  options.layers = 3;
  options.seed = 1;
  twin::CellWorld world = twin::CellWorld::DropPile(Config(), options);
  const hw::Kr5Kinematics kr5(Config().calibration.X_FlangeTcp);
  const hw::IkResult ik = kr5.Inverse(Config().robot.X_BaseTcp_camera_home, Config().robot.home);
  if (!ik.Reachable()) {
    state.SkipWithError(ik.reason.c_str());
    return;
  }
  world.SetArmJoints(ik.solutions[*ik.nearest].q);
  twin::CameraOptions camera_options;
  camera_options.noise = noise;
  twin::SimulatedCamera camera(Config(), world, camera_options);
  camera.Configure();
  camera.Activate();
  camera.Grab(std::chrono::milliseconds(1000));  // the renderer's first frame compiles shaders
  for (auto _ : state) benchmark::DoNotOptimize(camera.Grab(std::chrono::milliseconds(1000)));
  camera.Deactivate();
  camera.Cleanup();
}
void BM_CameraFrame(benchmark::State& state) { Frame(state, true); }
void BM_CameraFrameWithoutNoise(benchmark::State& state) { Frame(state, false); }
BENCHMARK(BM_CameraFrame)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_CameraFrameWithoutNoise)->Unit(benchmark::kMillisecond)->Iterations(5);
const RatioOf kNoiseCost("BM_CameraFrame/iterations:5", "BM_CameraFrameWithoutNoise/iterations:5");

}  // namespace
}  // namespace binpick::bench

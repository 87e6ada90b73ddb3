// How fast the twin makes a boat: generate and settle a 100-pellet, 3-layer pile (issue target:
// under 10 s wall), and how fast a settled pile simulates (real-time factor).
#include <chrono>

#include <benchmark/benchmark.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/twin/cell_world.hpp>

#include "bench_util.hpp"

namespace binpick::bench {
namespace {

const hw::CellConfig& Config() {
  static const hw::CellConfig config =
      hw::LoadCellConfig(std::string(BINPICK_SCENES_DIR) + "/cell.yaml");
  return config;
}

void BM_DropPile100(benchmark::State& state) {
  twin::PileOptions options;
  options.pellets = 100;
  options.layers = 3;
  double simulated_s = 0.0;
  for (auto _ : state) {
    options.seed = 1;  // the same pile every repetition: a fair comparison
    const twin::CellWorld world = twin::CellWorld::DropPile(Config(), options);
    simulated_s = world.SettleTime();
    benchmark::DoNotOptimize(world.PelletCount());
  }
  state.counters["settle_sim_s"] = simulated_s;
}
BENCHMARK(BM_DropPile100)->Unit(benchmark::kMillisecond)->Iterations(1);

// One simulated second of a settled 100-pellet pile; real-time factor = 1 s / this.
void BM_SettledPileOneSecond(benchmark::State& state) {
  twin::PileOptions options;
  options.pellets = 100;
  options.layers = 3;
  options.seed = 1;
  twin::CellWorld world = twin::CellWorld::DropPile(Config(), options);
  for (auto _ : state) world.Step(1.0);
}
BENCHMARK(BM_SettledPileOneSecond)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace binpick::bench

// How fast the twin makes a boat: generate and settle a 100-pellet, 3-layer pile (issue target:
// under 10 s wall), how fast the twin runs with the arm moving over a settled pile (real-time
// factor; target at least 10x), with the pile asleep and, as the baseline, awake, and a whole
// clearing of a 60-pellet boat as `binpick clear` runs it (simulated seconds per wall second).
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/twin/cell_world.hpp>
#include <binpick/twin/sim_robot.hpp>

#include "bench_util.hpp"
#include "test_config.hpp"

namespace binpick::bench {
namespace {

using test::Config;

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

// The arm over a settled 100-pellet pile: to the camera pose, then a scan sweep along the boat
// 60 mm above its floor at the configured scan speed, and back. The time is wall time per
// iteration; sim_s is the simulated time it covered, rtf their ratio.
void ArmOverPile(benchmark::State& state, bool sleep) {
  twin::PileOptions options;
  options.pellets = 100;
  options.layers = 3;
  options.seed = 1;
  twin::PhysicsOptions physics;
  physics.sleep = sleep;
  twin::CellWorld world = twin::CellWorld::DropPile(Config(), options, physics);
  twin::SimulatedRobot robot(Config(), world);
  robot.Configure();
  robot.Activate();
  const hw::Pose& X_BaseBoat = Config().boat.X_BaseBoat;
  hw::ScanCommand scan;
  scan.X_BaseTcp_start = X_BaseBoat * hw::FromKuka({-150, 0, 110, 0, 0, 180});
  scan.length_m = 0.30;
  scan.speed_mps = Config().robot.speeds.scan_speed_mps;
  const std::chrono::milliseconds timeout(60000);
  double simulated_s = 0.0;
  double wall_s = 0.0;
  for (auto _ : state) {
    const double t0 = world.Time();
    const auto w0 = std::chrono::steady_clock::now();
    for (const hw::RobotCommand& command :
         {hw::RobotCommand(hw::CameraPoseCommand{Config().robot.X_BaseTcp_camera_home}),
          hw::RobotCommand(scan),
          hw::RobotCommand(hw::CameraPoseCommand{Config().robot.X_BaseTcp_camera_home})}) {
      const hw::CommandResult r = robot.Execute(command, timeout);
      if (!r.Ok()) state.SkipWithError(r.detail.c_str());
    }
    wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
    simulated_s = world.Time() - t0;
  }
  state.counters["sim_s"] = simulated_s;
  state.counters["rtf"] = simulated_s / wall_s;
}

void BM_ArmOverSleepingPile(benchmark::State& state) { ArmOverPile(state, true); }
void BM_ArmOverAwakePile(benchmark::State& state) { ArmOverPile(state, false); }
BENCHMARK(BM_ArmOverSleepingPile)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_ArmOverAwakePile)->Unit(benchmark::kMillisecond)->Iterations(1);
const RatioOf kSleepingVsAwake("BM_ArmOverSleepingPile/iterations:1",
                               "BM_ArmOverAwakePile/iterations:1");

// `binpick clear` of the demo's boat (60 pellets, 3 layers, seed 1; scenes/cell.yaml), in this
// process: the time is wall time; sim_s the clearing's simulated time, rtf their ratio (issue
// 22's target: at least 20), s_per_pellet the cycle. The wall time is the command's
// (report.json's wall_time_s), making and settling the pile included: rtf is
// on the low side of the clearing's own.
void BM_ClearBoat60(benchmark::State& state) {
  const std::filesystem::path out = std::filesystem::temp_directory_path() /
                                    ("binpick_bench_clear_" + std::to_string(::getpid()));
  double simulated_s = 0.0;
  double wall_s = 0.0;
  double cycle_s = 0.0;
  for (auto _ : state) {
    std::ostringstream out_text;
    std::ostringstream err_text;
    const int code =
        control::RunCli({"clear", "--config", BINPICK_SCENES_DIR "/cell.yaml", "--pellets", "60",
                         "--layers", "3", "--seed", "1", "--report", out.string()},
                        out_text, err_text);
    std::ifstream in(out / "report.json");
    if (code != 0 || !in) {
      state.SkipWithError(("binpick clear failed: " + err_text.str()).c_str());
      break;
    }
    const nlohmann::json r = nlohmann::json::parse(in);
    if (!r.value("cleared", false)) state.SkipWithError("the boat was not cleared");
    simulated_s = r.at("sim_time_s").get<double>();
    wall_s = r.at("wall_time_s").get<double>();
    cycle_s = r.at("cycle_time_s_mean").get<double>();
  }
  std::filesystem::remove_all(out);
  state.counters["sim_s"] = simulated_s;
  state.counters["rtf"] = wall_s > 0.0 ? simulated_s / wall_s : 0.0;
  state.counters["s_per_pellet"] = cycle_s;
}
BENCHMARK(BM_ClearBoat60)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace binpick::bench

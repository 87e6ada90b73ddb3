// binpick scene: a seeded pellet pile in the twin, its ground truth and an overview picture.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <ostream>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/twin/cell_world.hpp>

#include "commands.hpp"
#include "twin_output.hpp"

namespace binpick::control::internal {

namespace {

struct SceneOptions : PileArgs {
  std::string out;
};

int Scene(CliContext& ctx, const SceneOptions& o) {
  const hw::CellConfig cfg = hw::LoadCellConfig(o.config);
  // Together or not at all; an earlier run's files go first.
  hw::OutputSet outputs(o.out, {"ground_truth.json", "scene.xml", "overview.png", "classes.png"});
  const std::filesystem::path out = outputs.Folder();

  const auto start = std::chrono::steady_clock::now();
  const twin::CellWorld world = MakePile(cfg, o, ctx.err);
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const std::vector<twin::PelletTruth> truths = world.Truth();  // ray casts: once
  const nlohmann::json truth = TruthJson(world, truths, cfg, o.seed, o.pellets, o.layers);
  WriteText(outputs.Stage("ground_truth.json"), truth.dump(2) + "\n");
  WriteText(outputs.Stage("scene.xml"), world.Mjcf());
  world.WriteOverviewPng(outputs.Stage("overview.png"));
  world.WriteTopViewPng(outputs.Stage("classes.png"));
  outputs.Commit();

  int counts[3] = {0, 0, 0};
  int outside = 0;
  int half_visible = 0;
  for (const twin::PelletTruth& t : truths) {
    ++counts[static_cast<int>(t.pellet_class)];
    outside += t.inside_boat ? 0 : 1;
    half_visible += t.visible_fraction >= 0.5 ? 1 : 0;
  }
  char summary[400];
  std::snprintf(summary, sizeof summary,
                "%d pellets, seed %llu: settled in %.2f s simulated (%.1f s wall); %d standing, %d "
                "lying, %d slanted; %d at least half visible from above; %d outside the boat\n",
                o.pellets, static_cast<unsigned long long>(o.seed), world.SettleTime(), wall_s,
                counts[static_cast<int>(twin::PelletClass::kStanding)],
                counts[static_cast<int>(twin::PelletClass::kLying)],
                counts[static_cast<int>(twin::PelletClass::kSlanted)], half_visible, outside);
  ctx.out << summary << "wrote " << (out / "ground_truth.json").string() << ", "
          << (out / "overview.png").string() << ", " << (out / "classes.png").string() << ", "
          << (out / "scene.xml").string() << "\n";
  return kExitOk;
}

}  // namespace

void AddSceneCommand(CLI::App& app, CliContext& ctx) {
  auto o = std::make_shared<SceneOptions>();
  CLI::App* scene = app.add_subcommand(
      "scene",
      "Drop a seeded pellet pile into the twin's boat; write its ground truth (JSON, mm), "
      "an overview picture (PNG) and the MuJoCo scene");
  AddPileOptions(*scene, *o, "seed of the pile");
  scene->add_option("--out", o->out, "output folder")->required();
  scene->callback(Guarded(ctx, [&ctx, o] { return Scene(ctx, *o); }));
}

void AddPileOptions(CLI::App& command, PileArgs& args, const std::string& seed_help) {
  args.config = hw::DefaultConfigPath().string();
  command.add_option("--config", args.config, "cell configuration")->capture_default_str();
  command.add_option("--pellets", args.pellets, "how many pellets")
      ->check(CLI::Range(1, twin::kMaxPellets))
      ->capture_default_str();
  command.add_option("--seed", args.seed, seed_help)->capture_default_str();
  command.add_option("--layers", args.layers, "levels the pellets fall from (1 to 3)")
      ->check(CLI::Range(1, 3))
      ->capture_default_str();
}

}  // namespace binpick::control::internal

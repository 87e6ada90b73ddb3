// binpick detect: perception on a saved scan; binpick eval-perception: perception against the
// twin's ground truth over many seeded scenes (metrics as REFERENCE.md defines them).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <ostream>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>
#include <binpick/perception/fusion.hpp>
#include <binpick/perception/image.hpp>
#include <binpick/twin/arm_model.hpp>
#include <binpick/twin/cell_world.hpp>

#include "clear_output.hpp"
#include "commands.hpp"
#include "evaluation.hpp"
#include "twin_output.hpp"
#include "twin_scan.hpp"

namespace binpick::control::internal {

namespace {

// ---- eval-perception ----------------------------------------------------------------------------

struct EvalOptions : PileArgs {
  int scenes = 20;
  bool fixed_count = false;  // --pellets given: every scene has that many
  int min_pellets = 60;
  int max_pellets = 100;
  std::string out;
  std::string twin_truth;      // the twin as built; perception uses --config's calibration
  std::optional<bool> fusion;  // --fusion/--no-fusion; else the configuration's perception.fusion
};

// The arm as built is off where its controller says it is, by a transform that changes slowly over
// the workspace (its absolute error): X_true = D * X_reported, D for the configuration at
// X_BaseTcp. What the sensors measure in the robot's frame is the world through D's inverse where
// they measured, and what a pick reaches is the robot's frame through D where it picks; both near
// the boat, so the pellets' truth is compared in the arm's frame there: D's inverse at the cup 20
// mm above the boat's floor centre, tool as at the camera home pose (the identity without an arm
// as built). The error against the real base alone goes into the report too.
hw::Pose ArmErrorAtTheBoat(const hw::CellConfig& truth) {
  if (!truth.robot.as_built) return hw::Pose::Identity();
  const hw::Kr5Kinematics kr5(truth.calibration.X_FlangeTcp);
  const hw::Pose X = hw::MakePose(truth.boat.X_BaseBoat * Eigen::Vector3d(0, 0, 0.02),
                                  truth.robot.X_BaseTcp_camera_home.linear());
  const hw::IkResult ik = kr5.Inverse(X, truth.robot.home);
  if (!ik.Reachable() || !ik.nearest) {
    throw Error("eval-perception: the arm as built cannot be compared at the boat: " + ik.reason);
  }
  const hw::Joints q = ik.solutions[*ik.nearest].q;
  twin::ArmModel arm(twin::ArmModel::DefaultModelPath(), *truth.robot.as_built);
  return arm.FlangePose(q) * kr5.ForwardFlange(q).inverse();
}

int EvalPerception(CliContext& ctx, const EvalOptions& o) {
  const hw::CellConfig cfg = hw::LoadCellConfig(o.config);
  // The twin as built (its sensors where the truth has them); perception uses cfg.
  const hw::CellConfig truth_cfg = o.twin_truth.empty() ? cfg : hw::LoadCellConfig(o.twin_truth);
  const bool fusion = o.fusion.value_or(cfg.perception.fusion);
  hw::OutputSet outputs(o.out, {"eval_perception.json"});  // the old one goes first
  const std::filesystem::path out = outputs.Folder();
  const double diameter = cfg.pellet.diameter_m;
  const hw::Pose D = ArmErrorAtTheBoat(truth_cfg);
  const hw::Pose D_inverse = D.inverse();
  Score without;  // the scan alone
  Score with;     // fused with the image
  perception::FusionStats fusion_total;
  std::vector<double> latencies_ms;
  std::vector<double> fusion_ms;
  nlohmann::json per_scene = nlohmann::json::array();
  for (int k = 0; k < o.scenes; ++k) {
    PileArgs pile = o;
    pile.seed = o.seed + static_cast<std::uint64_t>(k);
    // Pellet counts spread over the range, the same for the same seed.
    if (!o.fixed_count) {
      pile.pellets =
          o.min_pellets +
          static_cast<int>((pile.seed * 2654435761u) %
                           static_cast<std::uint64_t>(o.max_pellets - o.min_pellets + 1));
    }
    twin::CellWorld world = MakePile(truth_cfg, pile, ctx.err);
    const double latency_ms =
        std::chrono::duration<double, std::milli>(truth_cfg.calibration.scanner_time_offset)
            .count();
    // The twin as built; the PC plans the lanes and assembles the cloud with what it believes.
    const TwinScan scan = RunTwinScan(truth_cfg, world, {latency_ms, pile.seed, &cfg}, nullptr);
    const perception::Cloud& cloud = scan.sweep.cloud;
    const perception::DetectResult r = perception::Detect(cloud, cfg.boat, cfg.pellet);
    latencies_ms.push_back(r.latency_s * 1e3);
    const auto fuse0 = std::chrono::steady_clock::now();
    perception::FusionStats fs;
    const perception::DetectResult fused =
        perception::Fuse(r, scan.image, perception::CameraAt(cfg, cfg.robot.X_BaseTcp_camera_home),
                         cfg.pellet, {}, &fs);
    fusion_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - fuse0)
            .count());
    perception::AddFusionStats(fusion_total, fs);
    // In the arm's frame at the boat (ArmErrorAtTheBoat).
    std::vector<twin::PelletTruth> truth = world.Truth();
    for (twin::PelletTruth& t : truth) t.X_BasePellet = D_inverse * t.X_BasePellet;
    nlohmann::json scene_without = ScoreScene(r.detections, truth, diameter, without);
    nlohmann::json scene_with = ScoreScene(fused.detections, truth, diameter, with);
    nlohmann::json& main = fusion ? scene_with : scene_without;
    main.update({{"seed", pile.seed},
                 {"pellets", pile.pellets},
                 {"latency_ms", r.latency_s * 1e3},
                 {"fusion", FusionStatsJson(fs)},
                 {"correct_without_fusion", scene_without["correct"]},
                 {"correct_with_fusion", scene_with["correct"]}});
    per_scene.push_back(main);
    char line[240];
    std::snprintf(line, sizeof line,
                  "scene %d/%d (seed %llu, %d pellets): %d of %d half-visible found, %zu "
                  "detections, %d correct (%d with fusion), %.1f ms\n",
                  k + 1, o.scenes, static_cast<unsigned long long>(pile.seed), pile.pellets,
                  main["found"].get<int>(), main["half_visible"].get<int>(), r.detections.size(),
                  scene_without["correct"].get<int>(), scene_with["correct"].get<int>(),
                  r.latency_s * 1e3);
    ctx.err << line << std::flush;
  }
  const Score& s = fusion ? with : without;
  nlohmann::json report = {
      {"scenes", o.scenes},
      {"first_seed", o.seed},
      {"pellets_range", {o.min_pellets, o.max_pellets}},
      {"layers", o.layers},
      {"config", cfg.source.string()},
      {"twin_truth", truth_cfg.source.string()},
      {"arm_error_at_the_boat",
       {{"position_mm", D.translation().norm() * 1e3},
        {"angle_deg", hw::RadToDeg(Eigen::AngleAxisd(D.linear()).angle())},
        {"note",
         "the truth is compared in the arm's frame at the boat: the arm as built's "
         "absolute error there taken out (0 without robot.as_built)"}}},
      {"fusion", fusion},
      {"latency_ms",
       {{"median", Percentile(latencies_ms, 0.5)}, {"p95", Percentile(latencies_ms, 0.95)}}},
      {"fusion_latency_ms",
       {{"median", Percentile(fusion_ms, 0.5)}, {"p95", Percentile(fusion_ms, 0.95)}}},
      {"without_fusion", ScoreJson(without)},
      {"with_fusion", ScoreJson(with)},
      {"fusion_outcomes", FusionStatsJson(fusion_total)},
      {"definitions",
       "recall over pellets at least half visible from above; a detection is correct within "
       "0.1 x diameter and 5 deg (axis modulo the end-for-end flip); errors and class accuracy "
       "over detections within half a diameter of a pellet; by_class by the pellet's true class"},
      {"per_scene", per_scene},
  };
  report.update(ScoreJson(s));
  WriteText(outputs.Stage("eval_perception.json"), report.dump(2) + "\n");
  outputs.Commit();
  if (truth_cfg.robot.as_built) {
    char arm[200];
    std::snprintf(arm, sizeof arm,
                  "the arm as built is %.3f mm and %.4f deg off at the boat; the truth is "
                  "compared in its frame there\n",
                  D.translation().norm() * 1e3,
                  hw::RadToDeg(Eigen::AngleAxisd(D.linear()).angle()));
    ctx.out << arm;
  }
  char table[1000];
  std::snprintf(
      table, sizeof table,
      "perception over %d scenes (seeds %llu..%llu, %d-%d pellets, %d layers), fusion "
      "%s:\n"
      "  recall               %6.1f %%   (%d of %d half-visible pellets)\n"
      "  precision            %6.1f %%   (%d of %d detections)\n"
      "  position error       median %.3f mm, p95 %.3f mm (bias X %.3f Y %.3f Z %.3f mm)\n"
      "  axis error           median %.2f deg, p95 %.2f deg\n"
      "  class accuracy       %6.1f %%\n"
      "  latency              median %.1f ms, p95 %.1f ms (fusion: median %.1f ms)\n",
      o.scenes, static_cast<unsigned long long>(o.seed),
      static_cast<unsigned long long>(o.seed + static_cast<std::uint64_t>(o.scenes) - 1),
      o.min_pellets, o.max_pellets, o.layers, fusion ? "on" : "off", 100 * s.Recall(), s.found,
      s.half_visible, 100 * s.Precision(), s.correct, s.detections,
      Percentile(s.position_errors_mm, 0.5), Percentile(s.position_errors_mm, 0.95), s.BiasMm().x(),
      s.BiasMm().y(), s.BiasMm().z(), Percentile(s.axis_errors_deg, 0.5),
      Percentile(s.axis_errors_deg, 0.95), 100 * s.ClassAccuracy(), Percentile(latencies_ms, 0.5),
      Percentile(latencies_ms, 0.95), Percentile(fusion_ms, 0.5));
  ctx.out << table;
  // The ablation, by true class.
  ctx.out << "fusion ablation by class (without -> with fusion):\n"
          << "  class      pellets  recall %          position median mm   axis median deg\n";
  for (const hw::PelletPosture c :
       {hw::PelletPosture::kStanding, hw::PelletPosture::kLying, hw::PelletPosture::kSlanted}) {
    const ClassScore& a = without.by_class[static_cast<std::size_t>(c)];
    const ClassScore& b = with.by_class[static_cast<std::size_t>(c)];
    char row[200];
    std::snprintf(row, sizeof row,
                  "  %-9s  %7d  %6.1f -> %6.1f    %6.3f -> %6.3f      %5.2f -> %5.2f\n",
                  std::string(hw::ToString(c)).c_str(), a.half_visible,
                  a.half_visible ? 100.0 * a.found / a.half_visible : 0.0,
                  b.half_visible ? 100.0 * b.found / b.half_visible : 0.0,
                  Percentile(a.position_errors_mm, 0.5), Percentile(b.position_errors_mm, 0.5),
                  Percentile(a.axis_errors_deg, 0.5), Percentile(b.axis_errors_deg, 0.5));
    ctx.out << row;
  }
  {
    const ClassScore& a = without.partly_seen;
    const ClassScore& b = with.partly_seen;
    char row[260];
    std::snprintf(row, sizeof row,
                  "  partly seen (coverage < %.1f): %d detections, correct %d -> %d, position "
                  "median %.3f -> %.3f mm, p95 %.3f -> %.3f mm\n",
                  kPartlySeen, a.half_visible, a.found, b.found,
                  Percentile(a.position_errors_mm, 0.5), Percentile(b.position_errors_mm, 0.5),
                  Percentile(a.position_errors_mm, 0.95), Percentile(b.position_errors_mm, 0.95));
    ctx.out << row;
  }
  ctx.out << "  fusion: " << perception::DescribeFusion(fusion_total) << "\n"
          << "wrote " << (out / "eval_perception.json").string() << "\n";
  return kExitOk;
}

}  // namespace

void AddPerceptionCommands(CLI::App& app, CliContext& ctx) {
  auto e = std::make_shared<EvalOptions>();
  CLI::App* eval = app.add_subcommand(
      "eval-perception",
      "Perception against the twin's ground truth over seeded scenes: recall, precision, pose "
      "errors, class accuracy, latency");
  e->config = hw::DefaultConfigPath().string();
  e->layers = 3;
  eval->add_option("--config", e->config, "cell configuration")->capture_default_str();
  eval->add_option("--seed", e->seed, "the first scene's seed (scene k uses seed + k)")
      ->capture_default_str();
  CLI::Option* pellets = eval->add_option(
      "--pellets", e->pellets, "pellets in every scene (default: spread over --min/--max-pellets)");
  pellets->check(CLI::Range(1, twin::kMaxPellets));
  eval->add_option("--layers", e->layers, "levels the pellets fall from (1 to 3)")
      ->check(CLI::Range(1, 3))
      ->capture_default_str();
  eval->add_option("--scenes", e->scenes, "how many scenes")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  eval->add_option("--min-pellets", e->min_pellets, "fewest pellets in a scene")
      ->check(CLI::Range(1, twin::kMaxPellets))
      ->capture_default_str();
  eval->add_option("--max-pellets", e->max_pellets, "most pellets in a scene")
      ->check(CLI::Range(1, twin::kMaxPellets))
      ->capture_default_str();
  eval->add_option("--twin-truth", e->twin_truth,
                   "the twin as built (its sensors' mounts, lens and clock); perception uses "
                   "--config's calibration (default: the twin is --config)");
  AddFusionFlags(*eval, e->fusion,
                 "the headline figures with the scan's detections fused with the camera's image, "
                 "or not (the ablation table shows both either way)");
  eval->add_option("--out", e->out, "where eval_perception.json goes")
      ->default_val("out/eval")
      ->capture_default_str();
  eval->callback([&ctx, e, pellets] {
    e->fixed_count = pellets->count() > 0;
    if (e->fixed_count) e->min_pellets = e->max_pellets = e->pellets;
    if (e->max_pellets < e->min_pellets) {
      ctx.err << "binpick eval-perception: --max-pellets " << e->max_pellets
              << " is below --min-pellets " << e->min_pellets << "\nRun with --help for more "
              << "information.\n";
      ctx.exit_code = kExitUsage;
      return;
    }
    Guarded(ctx, [&ctx, e] { return EvalPerception(ctx, *e); })();
  });
}

}  // namespace binpick::control::internal

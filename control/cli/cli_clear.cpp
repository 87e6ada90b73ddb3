// binpick clear: clears a boat. On the twin (the default): a seeded pile, the simulated robot,
// scanner and camera, the cell controller; a progress line while it runs; report.json with the
// counts and times, and pictures (the first scan with its detections, the tube's mouth found,
// the final state). Exit code 0 only when the boat is cleared with every pellet in the collector.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include <binpick/control/cell_controller.hpp>
#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/kuka_robot.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/twin/virtual_controller.hpp>

#include "clear_output.hpp"
#include "cli_ui.hpp"
#include "commands.hpp"
#include "evaluation.hpp"
#include "interrupts.hpp"
#include "twin_cell.hpp"
#include "twin_output.hpp"

namespace binpick::control::internal {

namespace {

struct ClearArgs : PileArgs {
  std::string report = "out/clear";
  std::string robot = "twin";
  std::string krl = TwinCellOptions::DefaultKrlProgram().string();
  bool real_time = false;
  std::vector<double> tube_offset_mm;
  bool dry_run = false;
  double robot_wait_s = 3.0;
  std::optional<bool> fusion;  // --fusion/--no-fusion over the configuration's perception.fusion
  std::string twin_truth;      // the twin as built; the controller uses --config
  UiArgs ui;
};

// Pellets still in the boat or on the cup, by where the twin has them (the caller holds the
// world's lock). Not CellWorld::Truth: its visible fractions cast rays it would throw away.
int PelletsLeft(const twin::CellWorld& world) {
  int left = 0;
  for (int i = 0; i < world.PelletCount(); ++i) {
    const twin::PelletLocation l = world.Location(i);
    if (l == twin::PelletLocation::kBoat || l == twin::PelletLocation::kHeld) ++left;
  }
  return left;
}

int Clear(CliContext& ctx, const ClearArgs& a) {
  hw::CellConfig cfg = hw::LoadCellConfig(a.config);
  if (a.fusion) cfg.perception.fusion = *a.fusion;
  if (a.dry_run) {
    return DryRun(ctx, cfg, std::chrono::milliseconds(std::lround(a.robot_wait_s * 1e3)));
  }
  if (cfg.robot.backend != hw::RobotBackend::kTwin ||
      cfg.camera.backend != hw::CameraBackend::kTwin ||
      cfg.scanner.backend != hw::ScannerBackend::kTwin) {
    if (a.robot != "twin") {
      ctx.err << "binpick clear: --robot " << a.robot << " is the twin's; " << a.config
              << " selects the cell's devices\n";
      return kExitUsage;
    }
    return ClearCell(ctx, cfg, a.report,
                     std::chrono::milliseconds(std::lround(a.robot_wait_s * 1e3)), a.ui);
  }
  std::unique_ptr<UiSession> ui = UiSession::Start(a.ui, cfg, a.robot, ctx.err);
  ClearPictures pictures(cfg, a.report, ctx.err);
  const auto wall0 = std::chrono::steady_clock::now();
  TwinCellOptions to;
  to.pile = a;
  if (!a.twin_truth.empty()) {
    to.truth = hw::LoadCellConfig(a.twin_truth);
    if (to.truth->robot.backend != hw::RobotBackend::kTwin ||
        to.truth->camera.backend != hw::CameraBackend::kTwin ||
        to.truth->scanner.backend != hw::ScannerBackend::kTwin) {
      ctx.err << "binpick clear: --twin-truth " << a.twin_truth
              << " must describe the twin (every backend twin)\n";
      return kExitUsage;
    }
  }
  to.robot = a.robot == "kuka-twin" ? TwinRobot::kKukaTwin : TwinRobot::kSimulated;
  to.krl_program = a.krl;
  to.real_time = a.real_time;
  if (!a.tube_offset_mm.empty()) {
    if (!std::isfinite(a.tube_offset_mm[0]) || !std::isfinite(a.tube_offset_mm[1])) {
      ctx.err << "binpick clear: --tube-offset-mm: expected two finite numbers (mm)\n";
      return kExitUsage;
    }
    to.tube_offset_m = Eigen::Vector2d(a.tube_offset_mm[0], a.tube_offset_mm[1]) * 1e-3;
  }
  std::unique_ptr<TwinCell> cell = TwinCell::Make(cfg, to, ctx.err);
  int initial = 0;
  double sim0 = 0.0;
  {
    std::lock_guard lock(cell->world.Mutex());  // the KUKA twin's controller steps it
    initial = cell->world.PelletCount();
    sim0 = cell->world.Time();
    ctx.err << initial << " pellets settled in " << cell->world.SettleTime()
            << " s simulated; clearing\n";
  }

  ClearObserver observer = pictures.Observer();
  observer.progress = ProgressLines(ctx.err, [&](const ClearReport& r, CellState) {
    int left = 0;
    double sim = 0.0;
    {
      std::lock_guard lock(cell->world.Mutex());  // the KUKA twin's controller steps it
      left = PelletsLeft(cell->world);
      sim = cell->world.Time() - sim0;
    }
    const double rate = sim > 0 ? r.pellets_removed / sim * 3600 : 0.0;
    const double eta = r.pellets_removed > 0 ? left * sim / r.pellets_removed : 0.0;
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    char tail[160];
    std::snprintf(tail, sizeof tail,
                  " | %.0f pellets/h | %.0f s simulated, %.0f s wall | about %.0f s simulated left",
                  rate, sim, wall, eta);
    return "pellets left " + std::to_string(left) + " | " + ProgressCounts(r) + tail;
  });
  // The page follows the twin's robot until just before the cell goes, whatever ends the command.
  const UiFollowing following(ui.get(), cell->Robot());
  if (ui) {
    observer = ui->Bridge().Wrap(std::move(observer), [&] {
      std::lock_guard lock(cell->world.Mutex());  // the KUKA twin's controller steps it
      return PelletsLeft(cell->world);
    });
  }
  CellController controller(cfg, {cell->Robot(), cell->Camera(), cell->Scanner()}, ClearOptions{},
                            observer);
  ClearReport r;
  {
    const UiAttached attached(ui.get(), controller);
    const InterruptGuard interrupts = StopOnInterrupt(controller, "binpick clear");
    r = controller.Run();
  }
  // The KUKA twin's program ended by itself (a collision, a KRL error): that is the reason, not
  // the link it took with it.
  if (const std::string ended = cell->ControllerOutcome(); !r.cleared && !ended.empty())
    r.stop_reason += " (the KUKA twin's program ended: " + ended + ")";
  nlohmann::json kuka_json;
  if (const hw::KukaRobot* kuka = cell->Kuka()) {
    kuka_json = KukaLinkJson(*kuka);
    kuka_json.update({{"program", std::filesystem::path(a.krl).filename().string()},
                      {"mode", a.real_time ? "real-time" : "lock-step"},
                      {"late_answers", cell->Controller()->LateAnswers()}});
  }

  // What the twin knows: where every pellet ended, and what the robot touched.
  cell->Finish(0.5);  // the last pellet down the tube
  const std::string controller_outcome = cell->ControllerOutcome();
  if (cell->Kuka()) kuka_json["program_outcome"] = controller_outcome;
  const ClearingTally tally = TallyClearing(cell->world.Truth(), cell->Collisions());
  const int in_collector = tally.in_collector;
  const int in_boat = tally.in_boat;
  const int lost = tally.lost;
  const int collisions = tally.collisions;
  pictures.Write("final_state.png",
                 [&](const std::filesystem::path& f) { cell->world.WriteTopViewPng(f); });
  pictures.Write("final_overview.png",
                 [&](const std::filesystem::path& f) { cell->world.WriteOverviewPng(f); });
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const bool success = r.cleared && in_collector == initial && lost == 0;
  pictures.Finish(success);
  const double sim_s = cell->world.Time() - sim0;
  nlohmann::json report = ControllerReportJson(r);
  report.update(
      {{"success", success},
       {"robot", a.robot},
       {"seed", a.seed},
       {"layers", a.layers},
       {"pellets_initial", initial},
       {"pellets_in_collector", in_collector},
       {"pellets_left", in_boat},
       {"pellets_in_tube", tally.in_tube},
       {"pellets_at_tube_mouth", tally.at_mouth},
       {"pellets_lost", lost},
       {"lost_pellets", tally.lost_pellets},
       {"collisions", collisions},
       {"collision_list", tally.collision_list},
       {"tool_pellet_contacts", tally.pellet_contacts},
       {"sim_time_s", sim_s},
       {"wall_time_s", wall_s},
       {"tube_offset_true_mm", {cell->tube_offset_m.x() * 1e3, cell->tube_offset_m.y() * 1e3}},
       {"tube_localisation_error_mm",
        r.tube_mouth_Base.isZero() ? -1.0
                                   : (r.tube_mouth_Base.head<2>() -
                                      cell->world_config.tube.X_BaseTube.translation().head<2>())
                                             .norm() *
                                         1e3},
       {"kuka_link", kuka_json},
       {"pictures", pictures.List()}});
  const std::filesystem::path report_json = pictures.Commit(report.dump(2) + "\n");
  // (The arm stays on the page while it is served: it holds still.)
  if (ui) ui->Finish(r, report, report_json.parent_path());
  char line[300];
  std::snprintf(line, sizeof line,
                "%s: %d of %d pellets in the collector, %d left, %d lost; %d picks of %d "
                "attempts, %d scans, %d collisions; %.1f s simulated (%.2f s per pellet), %.1f s "
                "wall\n",
                success ? "cleared" : "NOT cleared", in_collector, initial, in_boat, lost, r.picks,
                r.attempts, r.scans, collisions, sim_s,
                r.pellets_removed > 0 ? r.total_s / r.pellets_removed : 0.0, wall_s);
  ctx.out << line;
  if (tally.at_mouth > 0)
    ctx.out << tally.at_mouth << " pellet(s) on the tube's mouth or jammed in it\n";
  if (!r.cleared) ctx.err << "stopped: " << r.stop_reason << "\n";
  ctx.out << "report: " << report_json.string() << "\n";
  if (ui) ui->Serve(ctx.err);
  return success ? 0 : 1;
}

}  // namespace

void AddClearCommand(CLI::App& app, CliContext& ctx) {
  auto a = std::make_shared<ClearArgs>();
  CLI::App* clear = app.add_subcommand(
      "clear",
      "Clear a boat: scan, find the pellets, pick each with suction and drop it into the tube "
      "until a scan shows the boat empty. On the twin: a seeded pile; writes report.json and "
      "pictures to --report");
  AddPileOptions(*clear, *a, "seed of the pile, the tube's offset and the sensors' noise");
  clear->add_option("--report", a->report, "output folder for report.json and the pictures")
      ->capture_default_str();
  clear
      ->add_option("--robot", a->robot,
                   "twin: the simulated robot; kuka-twin: the KUKA driver, the KRL program and "
                   "the virtual controller over loopback RSI")
      ->check(CLI::IsMember({"twin", "kuka-twin"}))
      ->capture_default_str();
  clear->add_option("--krl", a->krl, "the KUKA twin's KRL program (.src, its .dat beside it)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  clear->add_flag("--real-time", a->real_time,
                  "the KUKA twin in real time: each answer within RSI's 12 ms of wall time "
                  "(default: lock-step: the same motion every run)");
  clear
      ->add_option("--tube-offset-mm", a->tube_offset_mm,
                   "the twin's tube off its nominal position by X Y mm (default: seeded, within "
                   "the configured uncertainty)")
      ->expected(2)
      ->check(CLI::Range(-200.0, 200.0));
  clear
      ->add_option("--twin-truth", a->twin_truth,
                   "the twin as built (its arm, its sensors' mounts, lens and clock; e.g. "
                   "scenes/cell-as-built.yaml); the controller knows only --config")
      ->check(CLI::ExistingFile);
  AddFusionFlags(*clear, a->fusion, "refine each scan's pellets with the camera image, or not");
  AddDryRunOptions(*clear, a->dry_run, a->robot_wait_s);
  AddUiOptions(*clear, a->ui);
  clear->callback(Guarded(ctx, [&ctx, a] { return Clear(ctx, *a); }));
}

}  // namespace binpick::control::internal

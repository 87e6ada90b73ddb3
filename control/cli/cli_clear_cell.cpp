// binpick clear on the cell: the real KUKA link, camera and scanner under the cell controller.
// In every build (a production build without the twin has this and the dry run).
#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <ostream>

#include <nlohmann/json.hpp>

#include <binpick/control/cell_controller.hpp>
#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/kuka_robot.hpp>

#include "cell_factory.hpp"
#include "clear_output.hpp"
#include "cli_ui.hpp"
#include "commands.hpp"
#include "device_check.hpp"
#include "interrupts.hpp"

namespace binpick::control::internal {

int ClearCell(CliContext& ctx, const hw::CellConfig& cfg, const std::string& report,
              std::chrono::milliseconds robot_wait, const UiArgs& ui_args) {
  // The cell's devices, all of them, checked before anything else is said or written.
  try {
    RequireCellDevices(cfg, Needs{});
  } catch (const MixedDevices& e) {
    ctx.err << "binpick clear: " << e.what() << "\n";
    return kExitBadConfig;
  }
  if (const std::string missing = UncalibratedTransforms(cfg); !missing.empty()) {
    ctx.err << "binpick clear: " << cfg.source.string() << ": calibration:" << missing
            << " still the identity or the twin's nominal values; the cell cannot pick with "
               "them. Calibrate first (see the README)\n";
    return kExitBadConfig;
  }
  std::unique_ptr<UiSession> ui = UiSession::Start(ui_args, cfg, "cell", ctx.err);
  ClearPictures pictures(cfg, report, ctx.err);

  std::unique_ptr<Rig> rig;
  try {
    rig = MakeCellRig(cfg, Needs{}, robot_wait, ctx.err);
  } catch (const DeviceNotReady& e) {
    ctx.err << "binpick clear: " << e.what() << "\n(binpick clear --dry-run checks every device)\n";
    return kExitUnreachable;
  }
  hw::KukaRobot& robot = *rig->Kuka();

  const auto wall0 = std::chrono::steady_clock::now();
  ClearObserver observer = pictures.Observer();
  observer.progress = ProgressLines(ctx.err, [&](const ClearReport& r, CellState state) {
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    char tail[120];
    std::snprintf(tail, sizeof tail, " | %.0f pellets/h | %.0f s | ",
                  wall > 0 ? r.pellets_removed / wall * 3600 : 0.0, wall);
    return ProgressCounts(r) + tail + std::string(ToString(state));
  });
  // After the rig: the page stops following the KUKA driver before the rig takes it down.
  std::optional<UiFollowing> following;
  if (ui) {
    following.emplace(ui.get(), robot);
    observer = ui->Bridge().Wrap(std::move(observer));
  }
  ClearReport r;
  {
    CellController controller(cfg, rig->Devices(), ClearOptions{}, observer);
    const UiAttached attached(ui.get(), controller);
    const InterruptGuard interrupts = StopOnInterrupt(controller, "binpick clear");
    r = controller.Run();
  }
  pictures.Finish(r.cleared);
  nlohmann::json json = ControllerReportJson(r);
  json.update({{"config", cfg.source.string()},
               {"robot", "kuka"},
               {"wall_time_s",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count()},
               {"kuka_link", KukaLinkJson(robot)},
               {"pictures", pictures.List()}});
  const std::filesystem::path report_json = pictures.Commit(json.dump(2) + "\n");
  following.reset();
  if (ui) ui->Finish(r, json, report_json.parent_path());
  rig.reset();  // the devices down: the robot first
  ctx.out << (r.cleared ? "cleared" : "NOT cleared") << ": " << r.pellets_removed
          << " pellets placed; " << r.picks << " picks of " << r.attempts << " attempts, "
          << r.scans << " scans\n";
  if (!r.cleared) ctx.err << "stopped: " << r.stop_reason << "\n";
  ctx.out << "report: " << report_json.string() << "\n";
  if (ui) ui->Serve(ctx.err);
  return r.cleared ? kExitOk : kExitFailure;
}

}  // namespace binpick::control::internal

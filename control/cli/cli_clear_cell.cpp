// binpick clear on the cell: the real KUKA link, camera and scanner under the cell controller.
// In every build (a production build without the twin has this and the dry run).
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <ostream>
#include <thread>

#include <nlohmann/json.hpp>

#include <binpick/control/cell_controller.hpp>
#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/kuka_robot.hpp>

#include "cell_factory.hpp"
#include "clear_output.hpp"
#include "commands.hpp"
#include "device_check.hpp"

namespace binpick::control::internal {

namespace {

std::atomic<bool> g_interrupted{false};
// The first signal asks the run to stop; the handler then steps aside, so that a second one ends
// a run that does not stop (signal() is async-signal-safe; so is a lock-free atomic store).
extern "C" void OnInterrupt(int signal_number) {
  g_interrupted = true;
  std::signal(signal_number, SIG_DFL);
}

// Ctrl-C and SIGTERM while it lives: the run is asked to stop (the robot holds still); the
// handlers before it are restored at the end.
class InterruptGuard {
 public:
  explicit InterruptGuard(CellController& controller) {
    g_interrupted = false;
    old_int_ = std::signal(SIGINT, OnInterrupt);
    old_term_ = std::signal(SIGTERM, OnInterrupt);
    watcher_ = std::thread([this, &controller] {
      while (!done_) {
        if (g_interrupted.exchange(false)) {
          std::fputs("binpick clear: interrupted: stopping the robot (once more to end at once)\n",
                     stderr);
          controller.RequestStop();
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  ~InterruptGuard() {
    done_ = true;
    watcher_.join();
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }

 private:
  std::atomic<bool> done_{false};
  std::thread watcher_;
  void (*old_int_)(int) = SIG_DFL;
  void (*old_term_)(int) = SIG_DFL;
};

}  // namespace

int ClearCell(CliContext& ctx, const hw::CellConfig& cfg, const std::string& report,
              std::chrono::milliseconds robot_wait) {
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
  ClearReport r;
  {
    CellController controller(cfg, rig->Devices(), ClearOptions{}, observer);
    InterruptGuard interrupts(controller);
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
  rig.reset();  // the devices down: the robot first
  ctx.out << (r.cleared ? "cleared" : "NOT cleared") << ": " << r.pellets_removed
          << " pellets placed; " << r.picks << " picks of " << r.attempts << " attempts, "
          << r.scans << " scans\n";
  if (!r.cleared) ctx.err << "stopped: " << r.stop_reason << "\n";
  ctx.out << "report: " << report_json.string() << "\n";
  return r.cleared ? kExitOk : kExitFailure;
}

}  // namespace binpick::control::internal

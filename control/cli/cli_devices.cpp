// The real devices from the command line:
//   binpick devices                    what answers on the network, and which config entry it is
//   binpick camera grab --out F.png    one frame from the GigE Vision camera
//   binpick scanner grab --out DIR     profiles from the scanCONTROL
// and the dry run behind `binpick clear --dry-run`: connect to and check every device without
// moving the robot.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <thread>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/gige_camera.hpp>
#include <binpick/hw/kuka_robot.hpp>
#include <binpick/hw/png.hpp>
#include <binpick/hw/scancontrol.hpp>
#include <binpick/perception/cloud.hpp>

#include "cell_factory.hpp"
#include "cli_ui.hpp"
#include "commands.hpp"
#include "device_check.hpp"
#include "pictures.hpp"

namespace binpick::control::internal {

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// Which configured device a discovered one is, if any.
std::string MatchOf(const hw::CellConfig& cfg, const hw::GigEDeviceInfo& d) {
  const hw::BaslerConfig& b = cfg.camera.basler;
  if ((!b.address.empty() && b.address == d.address) ||
      (!b.serial.empty() && b.serial == d.serial)) {
    if (!b.address.empty() && !b.serial.empty() && (b.address != d.address || b.serial != d.serial))
      return "camera? camera.basler.address " + b.address + " and serial " + b.serial +
             " name different devices";
    return "camera (camera.basler." + std::string(b.address == d.address ? "address" : "serial") +
           ")";
  }
  const hw::ScanControlConfig& s = cfg.scanner.scancontrol;
  if ((!s.address.empty() && s.address == d.address) || (!s.serial.empty() && s.serial == d.serial))
    return "scanner (scanner.scancontrol." +
           std::string(s.address == d.address ? "address" : "serial") + ")";
  const bool scancontrol = Lower(d.model).find("scancontrol") != std::string::npos ||
                           Lower(d.vendor).find("epsilon") != std::string::npos;
  if (scancontrol && s.address.empty() && s.serial.empty())
    return "scanner (the first scanCONTROL found: scanner.scancontrol.address is empty)";
  return "";
}

int Devices(CliContext& ctx, const std::string& config) {
  const hw::CellConfig cfg = hw::LoadCellConfig(config);
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<hw::GigEDeviceInfo> found = hw::DiscoverGigEDevices();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  char line[400];
  std::snprintf(line, sizeof line, "GigE Vision discovery (Aravis, %.1f s): %zu device%s\n", took,
                found.size(), found.size() == 1 ? "" : "s");
  ctx.out << line;
  bool camera_found = false, scanner_found = false;
  for (const hw::GigEDeviceInfo& d : found) {
    const std::string match = MatchOf(cfg, d);
    camera_found = camera_found || match.rfind("camera (", 0) == 0;
    scanner_found = scanner_found || match.rfind("scanner", 0) == 0;
    std::snprintf(line, sizeof line, "  %-28s serial %-14s %-15s %-10s %s\n",
                  (d.vendor + " " + d.model).c_str(), d.serial.c_str(), d.address.c_str(),
                  d.protocol.c_str(), match.empty() ? "not in the configuration" : match.c_str());
    ctx.out << line;
  }
  ctx.out << "Configured in " << config << ":\n";
  if (cfg.robot.backend == hw::RobotBackend::kKuka) {
    ctx.out << "  robot    kuka: the controller " << cfg.robot.kuka.controller_address
            << " connects to this PC on " << cfg.robot.kuka.listen_address << ":"
            << cfg.robot.kuka.port
            << "; it does not answer discovery (binpick clear --dry-run waits for it)\n";
  } else {
    ctx.out << "  robot    twin\n";
  }
  if (cfg.camera.backend == hw::CameraBackend::kBasler) {
    const hw::BaslerConfig& b = cfg.camera.basler;
    ctx.out << "  camera   basler at " << (b.address.empty() ? "(any address)" : b.address)
            << (b.serial.empty() ? "" : ", serial " + b.serial) << ": "
            << (camera_found ? "found" : "NOT FOUND") << "\n";
  } else {
    ctx.out << "  camera   twin\n";
  }
  if (cfg.scanner.backend == hw::ScannerBackend::kScanControl) {
    const hw::ScanControlConfig& s = cfg.scanner.scancontrol;
    ctx.out << "  scanner  scancontrol " << cfg.scanner.model << " at "
            << (s.address.empty() ? "(the first found)" : s.address)
            << (s.serial.empty() ? "" : ", serial " + s.serial) << ": "
            << (scanner_found ? "found" : "NOT FOUND")
            << (hw::ScanControlSdkAvailable() ? "" : "; this build has no scanCONTROL SDK") << "\n";
  } else {
    ctx.out << "  scanner  twin\n";
  }
  // A configured device that did not answer is a finding, not a listing: exit 4 as the dry run.
  const bool missing = (cfg.camera.backend == hw::CameraBackend::kBasler && !camera_found) ||
                       (cfg.scanner.backend == hw::ScannerBackend::kScanControl && !scanner_found);
  if (missing) {
    ctx.err << "binpick devices: a configured device was not found (NOT FOUND above)\n";
    return kExitUnreachable;
  }
  return kExitOk;
}

int CameraGrab(CliContext& ctx, const std::string& config, const std::string& out, int timeout_ms) {
  const hw::CellConfig cfg = hw::LoadCellConfig(config);
  if (cfg.camera.backend != hw::CameraBackend::kBasler) {
    ctx.err << "binpick camera grab: camera.backend is " << hw::ToString(cfg.camera.backend)
            << " in " << config
            << ": this command drives the real camera (camera.backend: basler, see "
               "scenes/site-example.yaml)\n";
    return kExitBadConfig;
  }
  // --timeout-ms bounds the opening too (the longer of it and 1 s), not only the frame's wait.
  hw::CellConfig bounded = cfg;
  bounded.camera.basler.timeout = std::chrono::milliseconds(timeout_ms);
  auto camera = MakeCamera(bounded);
  camera->Configure();
  camera->Activate();
  const hw::Image image = camera->Grab(std::chrono::milliseconds(timeout_ms));
  const std::string stats = camera->StatsLine();
  const hw::CameraInfo info = camera->Info();
  camera->Deactivate();
  camera->Cleanup();
  hw::WriteGreyPng(image, out);
  double sum = 0;
  for (std::uint8_t p : image.pixels) sum += p;
  char line[300];
  std::snprintf(line, sizeof line, "%s serial %s: frame %llu, %d x %d px, mean grey %.1f\n",
                info.model.c_str(), info.serial.c_str(),
                static_cast<unsigned long long>(image.frame_id), image.width, image.height,
                image.pixels.empty() ? 0.0 : sum / static_cast<double>(image.pixels.size()));
  ctx.out << line << stats << "\nwrote " << out << "\n";
  return kExitOk;
}

int ScannerGrab(CliContext& ctx, const std::string& config, const std::string& out, int profiles,
                int timeout_ms) {
  const hw::CellConfig cfg = hw::LoadCellConfig(config);
  if (cfg.scanner.backend != hw::ScannerBackend::kScanControl) {
    ctx.err << "binpick scanner grab: scanner.backend is " << hw::ToString(cfg.scanner.backend)
            << " in " << config
            << ": this command drives the real scanner (scanner.backend: scancontrol, see "
               "scenes/site-example.yaml)\n";
    return kExitBadConfig;
  }
  // An earlier grab's files go first; this one's appear together, or not at all.
  hw::OutputSet outputs(out, {"profiles.bin", "last_profile.png"});
  auto scanner = MakeScanner(cfg);
  scanner->Configure();
  scanner->Activate();
  scanner->StartAcquisition();
  std::vector<hw::Profile> got;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (static_cast<int>(got.size()) < profiles && std::chrono::steady_clock::now() < deadline) {
    std::vector<hw::Profile> batch = scanner->Read(static_cast<std::size_t>(profiles) - got.size(),
                                                   std::chrono::milliseconds(100));
    for (hw::Profile& p : batch) got.push_back(std::move(p));
  }
  scanner->StopAcquisition();
  const hw::ScannerInfo info = scanner->Info();
  const hw::AcquisitionStats stats = scanner->Stats();
  scanner->Deactivate();
  scanner->Cleanup();
  if (got.empty()) {
    ctx.err << "binpick scanner grab: no profile within " << timeout_ms << " ms\n";
    return kExitFailure;
  }
  perception::WriteProfiles(got, outputs.Stage("profiles.bin"));
  WriteProfilePng(got.back(), info, outputs.Stage("last_profile.png"));
  outputs.Commit();
  const std::filesystem::path& dir = outputs.Folder();
  int valid = 0;
  for (const hw::ProfilePoint& q : got.back().points) valid += q.Valid();
  ctx.out << info.model << " serial " << info.serial << ": " << got.size() << " profiles ("
          << stats.lost_profiles << " lost), the last with " << valid << " of "
          << got.back().points.size() << " points\nwrote " << (dir / "profiles.bin").string()
          << " and " << (dir / "last_profile.png").string() << "\n";
  return kExitOk;
}

}  // namespace

int DryRun(CliContext& ctx, const hw::CellConfig& cfg, std::chrono::milliseconds robot_wait) {
  ctx.out << "Dry run of " << cfg.source.string()
          << (cfg.name.empty() ? "" : " (cell '" + cfg.name + "')")
          << ": connecting to every device; the robot does not move.\n";
  const std::vector<DeviceCheck> checks = CheckDevices(cfg, robot_wait, [&](const DeviceCheck& c) {
    char head[64];
    std::snprintf(head, sizeof head, "  %-8s %-12s %-8s ", c.device.c_str(), c.backend.c_str(),
                  c.ok ? "ok" : "MISSING");
    ctx.out << head << c.what << "\n" << std::flush;
  });
  const auto problems =
      std::count_if(checks.begin(), checks.end(), [](const DeviceCheck& c) { return !c.ok; });
  if (problems == 0) {
    ctx.out << "Every device answered.\n";
    return kExitOk;
  }
  ctx.out << problems << " problem" << (problems == 1 ? "" : "s")
          << ": the cell is not ready to clear.\n";
  return kExitUnreachable;
}

void AddFusionFlags(CLI::App& command, std::optional<bool>& fusion, const std::string& what) {
  // CLI11 passes the flags' count, the negated one counting -1: both given add up to 0.
  command.add_flag_function(
      "--fusion,!--no-fusion",
      [&fusion](std::int64_t n) {
        if (n == 0) throw CLI::ValidationError("--fusion/--no-fusion", "give one, not both");
        fusion = n > 0;
      },
      what + " (default: the configuration's perception.fusion)");
}

void AddDryRunOptions(CLI::App& clear, bool& dry_run, double& robot_wait_s) {
  clear.add_flag("--dry-run", dry_run,
                 "connect to and check every device of --config without moving the robot; list "
                 "what is missing or misconfigured (exit 4 if anything is)");
  clear
      .add_option(
          "--robot-wait-s", robot_wait_s,
          "how long the KUKA controller has to connect (the dry run, and clearing on the cell)")
      ->check(CLI::Range(0.1, 600.0))
      ->capture_default_str();
}

// `clear` in a build without the twin: a site's devices are still checked (--dry-run) and the
// boat cleared on the cell; the KUKA link is the only robot.
void AddCellClearCommand(CLI::App& app, CliContext& ctx) {
  auto config = std::make_shared<std::string>(hw::DefaultConfigPath().string());
  struct DryRunArgs {
    bool dry_run = false;
    double robot_wait_s = 3.0;
    std::string report = "out/clear";
    std::optional<bool> fusion;
    UiArgs ui;
  };
  auto dry = std::make_shared<DryRunArgs>();
  CLI::App* clear = app.add_subcommand(
      "clear",
      "Clear a boat with the cell's devices (this build has no twin); --dry-run checks them "
      "without moving the robot");
  clear->add_option("--config", *config, "cell configuration")->capture_default_str();
  AddDryRunOptions(*clear, dry->dry_run, dry->robot_wait_s);
  clear->add_option("--report", dry->report, "output folder for report.json and the pictures")
      ->capture_default_str();
  AddFusionFlags(*clear, dry->fusion, "refine each scan's pellets with the camera image, or not");
  AddUiOptions(*clear, dry->ui);
  clear->callback(Guarded(ctx, [&ctx, config, dry] {
    hw::CellConfig cfg = hw::LoadCellConfig(*config);
    if (dry->fusion) cfg.perception.fusion = *dry->fusion;
    const auto wait = std::chrono::milliseconds(std::lround(dry->robot_wait_s * 1e3));
    return dry->dry_run ? DryRun(ctx, cfg, wait) : ClearCell(ctx, cfg, dry->report, wait, dry->ui);
  }));
}

void AddDeviceCommands(CLI::App& app, CliContext& ctx) {
  auto config = std::make_shared<std::string>(hw::DefaultConfigPath().string());

  CLI::App* devices = app.add_subcommand(
      "devices", "List the GigE Vision devices on the network and which config entry each is");
  devices->add_option("--config", *config, "cell configuration")->capture_default_str();
  devices->callback(Guarded(ctx, [&ctx, config] { return Devices(ctx, *config); }));

  struct GrabArgs {
    std::string out;
    int timeout_ms = 2000;
    int profiles = 100;
  };
  auto camera_args = std::make_shared<GrabArgs>();
  CLI::App* camera = app.add_subcommand("camera", "The real camera (camera.backend: basler)");
  camera->require_subcommand(1);
  CLI::App* camera_grab = camera->add_subcommand("grab", "Grab one frame and write it as PNG");
  camera_grab->add_option("--config", *config, "cell configuration")->capture_default_str();
  camera_grab->add_option("--out", camera_args->out, "PNG file to write")->required();
  camera_grab->add_option("--timeout-ms", camera_args->timeout_ms, "longest wait for the frame")
      ->check(CLI::Range(1, 60000))
      ->capture_default_str();
  camera_grab->callback(Guarded(ctx, [&ctx, config, camera_args] {
    return CameraGrab(ctx, *config, camera_args->out, camera_args->timeout_ms);
  }));

  auto scanner_args = std::make_shared<GrabArgs>();
  scanner_args->timeout_ms = 5000;
  CLI::App* scanner =
      app.add_subcommand("scanner", "The real laser scanner (scanner.backend: scancontrol)");
  scanner->require_subcommand(1);
  CLI::App* scanner_grab = scanner->add_subcommand(
      "grab", "Record profiles: DIR/profiles.bin and the last one as DIR/last_profile.png");
  scanner_grab->add_option("--config", *config, "cell configuration")->capture_default_str();
  scanner_grab->add_option("--out", scanner_args->out, "output folder")->required();
  scanner_grab->add_option("--profiles", scanner_args->profiles, "how many profiles")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  scanner_grab->add_option("--timeout-ms", scanner_args->timeout_ms, "longest wait for them all")
      ->check(CLI::Range(1, 600000))
      ->capture_default_str();
  scanner_grab->callback(Guarded(ctx, [&ctx, config, scanner_args] {
    return ScannerGrab(ctx, *config, scanner_args->out, scanner_args->profiles,
                       scanner_args->timeout_ms);
  }));
}

}  // namespace binpick::control::internal

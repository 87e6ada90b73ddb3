#include "device_check.hpp"

#include <algorithm>
#include <exception>
#include <optional>
#include <string>
#include <string_view>

#include <binpick/hw/gige_camera.hpp>
#include <binpick/hw/kuka_robot.hpp>
#include <binpick/hw/scancontrol.hpp>

#include "cell_factory.hpp"

#ifndef BINPICK_TWIN_CONFIG
#define BINPICK_TWIN_CONFIG "scenes/cell.yaml"
#endif

namespace binpick::control::internal {

namespace {

bool IsIdentity(const hw::Pose& p) { return p.isApprox(hw::Pose::Identity(), 1e-12); }

}  // namespace

std::string UncalibratedTransforms(const hw::CellConfig& cfg) {
  // Placeholders: the identity, or the twin's nominal values that site-example.yaml carries.
  std::optional<hw::CellConfig> twin;
  try {
    twin = hw::LoadCellConfig(BINPICK_TWIN_CONFIG);
  } catch (const std::exception&) {
    // without the twin's file only the identity is known to be a placeholder
  }
  std::string missing;
  const auto placeholder = [&](const char* key, const hw::Pose& site, const hw::Pose& nominal) {
    if (IsIdentity(site) || (twin && site.isApprox(nominal, 1e-12)))
      missing += std::string(" ") + key;
  };
  const hw::Calibration nominal = twin ? twin->calibration : hw::Calibration{};
  placeholder("X_FlangeTcp", cfg.calibration.X_FlangeTcp, nominal.X_FlangeTcp);
  placeholder("X_FlangeCamera", cfg.calibration.X_FlangeCamera, nominal.X_FlangeCamera);
  placeholder("X_FlangeScanner", cfg.calibration.X_FlangeScanner, nominal.X_FlangeScanner);
  return missing;
}

std::vector<DeviceCheck> CheckDevices(const hw::CellConfig& cfg,
                                      std::chrono::milliseconds robot_wait,
                                      const std::function<void(const DeviceCheck&)>& on_check) {
  std::vector<DeviceCheck> checks;
  const auto report = [&](const char* device, std::string_view backend, bool ok,
                          const std::string& what) {
    checks.push_back({device, std::string(backend), ok, what});
    if (on_check) on_check(checks.back());
  };

  // The robot: the driver itself listens; the controller must connect and its <Rob> documents
  // be answered. Nothing is commanded: the program keeps waiting for a command.
  if (cfg.robot.backend == hw::RobotBackend::kKuka) {
    try {
      const std::unique_ptr<hw::KukaRobot> driver = MakeKukaRobot(cfg);
      hw::KukaRobot& robot = *driver;
      robot.Configure();
      const bool connected = robot.WaitConnected(robot_wait);
      const hw::KukaLinkStats link = robot.LinkStats();
      if (connected) {
        const hw::RobotState state = robot.LatestState();
        report("robot", "kuka", !state.fault,
               "the controller at " + cfg.robot.kuka.controller_address + " is connected: TCP " +
                   hw::FormatKuka(hw::ToKuka(state.X_BaseTcp)) + ", status " +
                   std::to_string(state.status) + (state.fault ? " (a fault)" : "") + ", vacuum " +
                   (state.vacuum ? "on" : "off") +
                   "; closing the link stops RSI: acknowledge it on the pendant");
      } else if (link.connections > 0) {
        // A peer came from the controller's address but never sent a <Rob> that parsed: that is
        // not "nobody there".
        std::string why = "the controller at " + cfg.robot.kuka.controller_address + " connected " +
                          std::to_string(link.connections) +
                          " time(s) but sent no valid <Rob> within " +
                          std::to_string(robot_wait.count()) + " ms";
        if (link.malformed > 0)
          why += ": " + std::to_string(link.malformed) + " document(s) did not parse";
        if (link.silences > 0)
          why += "; it went silent " + std::to_string(link.silences) + " time(s)";
        why += " (is BinpickRsi.xml's SEND list the one krl/ ships?)";
        report("robot", "kuka", false, why);
      } else {
        std::string why = "no controller connected to " + cfg.robot.kuka.listen_address + ":" +
                          std::to_string(robot.Port()) + " within " +
                          std::to_string(robot_wait.count()) + " ms (expected from " +
                          cfg.robot.kuka.controller_address +
                          "): is the KRL program running and BinpickRsi.xml pointing at this PC?";
        if (link.refused_peers > 0)
          why += " " + std::to_string(link.refused_peers) +
                 " connection(s) from other addresses "
                 "were refused";
        if (link.malformed > 0)
          why += " " + std::to_string(link.malformed) + " document(s) did not parse";
        report("robot", "kuka", false, why);
      }
      robot.Cleanup();
    } catch (const std::exception& e) {
      report("robot", "kuka", false, e.what());
    }
  } else {
    report("robot", "twin", true, "simulated");
  }

  // The camera: open, apply every setting, grab one frame, compare its size with the intrinsics.
  if (cfg.camera.backend == hw::CameraBackend::kBasler) {
    try {
      // A software trigger for the check, whatever the cell uses: nothing pulses the line
      // while the robot stands still.
      hw::CellConfig check = cfg;
      check.camera.trigger = hw::TriggerMode::kSoftware;
      auto camera = MakeCamera(check);
      camera->Configure();
      camera->Activate();
      const hw::Image image = camera->Grab(cfg.camera.basler.timeout);
      const hw::CameraInfo info = camera->Info();
      camera->Deactivate();
      camera->Cleanup();
      const hw::CameraIntrinsics& k = cfg.camera.intrinsics;
      const bool size_ok = image.width == k.width_px && image.height == k.height_px;
      report(
          "camera", "basler", size_ok,
          info.model + " serial " + info.serial + ", a " + std::to_string(image.width) + " x " +
              std::to_string(image.height) + " frame" +
              (size_ok ? ""
                       : "; camera.intrinsics are for " + std::to_string(k.width_px) + " x " +
                             std::to_string(k.height_px) + ": calibrate again or fix the region"));
    } catch (const std::exception& e) {
      report("camera", "basler", false, e.what());
    }
  } else {
    report("camera", "twin", true, "simulated");
  }

  // The scanner: connect (model and serial checked), apply rate, resolution and exposure, read.
  if (cfg.scanner.backend == hw::ScannerBackend::kScanControl) {
    try {
      auto scanner = MakeScanner(cfg);
      scanner->Configure();
      scanner->Activate();
      scanner->StartAcquisition();
      const std::vector<hw::Profile> got = scanner->Read(10, std::chrono::milliseconds(1000));
      scanner->StopAcquisition();
      const hw::ScannerInfo info = scanner->Info();
      scanner->Deactivate();
      scanner->Cleanup();
      const auto reflections =
          got.empty() ? 0L
                      : std::count_if(got[0].points.begin(), got[0].points.end(),
                                      [](const hw::ProfilePoint& q) { return q.Valid(); });
      report("scanner", "scancontrol", !got.empty(),
             info.model + " serial " + info.serial + ": " +
                 (got.empty() ? std::string("no profile within 1 s")
                              : std::to_string(got.size()) + " profiles read, the first with " +
                                    std::to_string(reflections) + " points"));
    } catch (const std::exception& e) {
      report("scanner", "scancontrol", false, e.what());
    }
  } else {
    report("scanner", "twin", true, "simulated");
  }

  // A site's calibration must not be the defaults' placeholders.
  const bool real = cfg.robot.backend == hw::RobotBackend::kKuka ||
                    cfg.camera.backend == hw::CameraBackend::kBasler ||
                    cfg.scanner.backend == hw::ScannerBackend::kScanControl;
  if (real) {
    const std::string missing = UncalibratedTransforms(cfg);
    report("calib", "", missing.empty(),
           missing.empty() ? "the tool, camera and scanner transforms are the site's own"
                           : "calibration:" + missing +
                                 " still the identity or the twin's nominal values: not "
                                 "calibrated");
  }
  return checks;
}

}  // namespace binpick::control::internal

// binpick calibrate camera|hand-eye|scanner|time-offset: parses the options, runs a calibration
// session (control/src/calibration_session.hpp: record views or sweeps with the robot on the twin
// or the cell, or load a folder recorded earlier with --from; solve) and writes the result with
// its residuals into a new copy of the cell configuration.
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/perception/calibration.hpp>

#include "calibration_session.hpp"
#include "clear_output.hpp"
#include "commands.hpp"
#include "config_edit.hpp"

namespace binpick::control::internal {

namespace {

using Kind = CalibrationKind;

std::string ReadText(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw Error("cannot read '" + file.string() + "'");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

int Calibrate(CliContext& ctx, Kind kind, const CalibrationSettings& a) {
  const hw::CellConfig cfg = hw::LoadCellConfig(a.config);
  std::optional<hw::CellConfig> truth;
  const bool on_twin = a.from.empty() && cfg.robot.backend == hw::RobotBackend::kTwin;
  if (!a.twin_truth.empty()) {
    if (a.from.empty() && !on_twin) {
      ctx.err << "binpick calibrate: --twin-truth is for the twin, and " << cfg.source.string()
              << " selects the cell's robot (" << hw::ToString(cfg.robot.backend) << ")\n";
      return kExitUsage;
    }
    truth = hw::LoadCellConfig(a.twin_truth);
  } else if (on_twin) {
    truth = cfg;
  }
  // The new configuration's name, known before the robot moves: a given one must not exist; the
  // default is the first of cell.calibrated.yaml, cell.calibrated-2.yaml, ... that does not.
  const std::filesystem::path dir_planned =
      !a.from.empty() ? std::filesystem::path(a.from)
      : a.out.empty() ? std::filesystem::path(std::string("out/calibrate/") + NameOf(kind))
                      : std::filesystem::path(a.out);
  std::filesystem::path written;
  if (!a.write.empty()) {
    written = a.write;
    if (std::filesystem::exists(written)) {
      ctx.err << "binpick calibrate: '" << written.string()
              << "' exists already: a configuration is never overwritten; name a new file\n";
      return kExitFailure;
    }
  } else {
    written = dir_planned / "cell.calibrated.yaml";
    for (int k = 2; std::filesystem::exists(written); ++k)
      written = dir_planned / ("cell.calibrated-" + std::to_string(k) + ".yaml");
  }
  std::filesystem::path dir;
  // A folder this run makes goes again when the run refuses before it records anything.
  std::optional<hw::OutputSet> made;
  if (a.from.empty()) {
    made.emplace(dir_planned, std::vector<std::string>{});
    dir = dir_planned;
    const Targets targets = MakeTargets(cfg, a, kind);
    const std::unique_ptr<Rig> rig_made =
        MakeRig(cfg, truth ? *truth : cfg, targets, kind, a, ctx.err);
    if (!rig_made) return kExitUnreachable;
    Rig& rig = *rig_made;
    try {
      if (kind == Kind::kCamera || kind == Kind::kHandEye)
        RecordCameraViews(ctx.err, rig, cfg, targets, a, dir, kind);
      else
        RecordSweeps(ctx.err, rig, cfg, targets, a, dir, kind);
    } catch (const perception::CalibrationError&) {
      throw;
    } catch (const Error& e) {
      ctx.err << "binpick calibrate: " << e.what() << "\n(the recording so far is in "
              << dir.string() << ", incomplete; no configuration written)\n";
      made->Commit();
      return kExitFailure;
    }
    made->Commit();  // the recording stays, whatever the solve says
    ctx.err << "recorded in " << dir.string() << "\n";
  } else {
    dir = a.from;
    if (!std::filesystem::is_directory(dir)) throw Error("--from '" + a.from + "' is not a folder");
  }

  Outcome o;
  try {
    switch (kind) {
      case Kind::kCamera:
        o = SolveCamera(LoadViews(dir, ctx.err), dir, truth);
        break;
      case Kind::kHandEye:
        o = SolveHandEye(LoadViews(dir, ctx.err), cfg, dir, truth);
        break;
      case Kind::kScanner:
        o = SolveScanner(LoadSweeps(dir, cfg), cfg, truth);
        break;
      case Kind::kTimeOffset:
        o = SolveTimeOffset(LoadSweeps(dir, cfg), cfg, truth);
        break;
    }
  } catch (const perception::CalibrationError& e) {
    ctx.err << "binpick calibrate " << NameOf(kind) << ": " << e.what() << "\n(data in "
            << dir.string() << "; nothing written)\n";
    return kExitFailure;
  }

  // The new configuration: the given one's text with the results set in it.
  std::string text = ReadText(cfg.source);
  for (const auto& [path, value] : o.edits) text = SetYamlValue(text, path, value);
  hw::ParseCellConfig(text, written.string());  // what is written must load
  WriteNewFile(written, text);
  nlohmann::json report = o.json;
  report["kind"] = NameOf(kind);
  report["config"] = cfg.source.string();
  report["written"] = written.string();
  if (!a.twin_truth.empty()) report["twin_truth"] = a.twin_truth;
  WriteText(dir / "calibration.json", report.dump(2) + "\n");
  ctx.out << "calibrate " << NameOf(kind) << ":\n";
  for (const std::string& line : o.lines) ctx.out << "  " << line << "\n";
  ctx.out << "wrote " << written.string() << " (from " << cfg.source.string() << ") and "
          << (dir / "calibration.json").string() << "\n";
  return kExitOk;
}

}  // namespace

void AddCalibrateCommand(CLI::App& app, CliContext& ctx) {
  CLI::App* calibrate = app.add_subcommand(
      "calibrate",
      "calibrate the camera, its mount (hand-eye), the scanner's mount or the scanner's clock: "
      "record views or sweeps of a target with the robot (twin or cell), or solve a recording "
      "again (--from), and write the result into a new configuration file");
  calibrate->require_subcommand(1);
  for (const Kind kind : {Kind::kCamera, Kind::kHandEye, Kind::kScanner, Kind::kTimeOffset}) {
    const char* help = kind == Kind::kCamera ? "camera intrinsics from views of a checkerboard"
                       : kind == Kind::kHandEye
                           ? "X_FlangeCamera from views of a fixed checkerboard (the intrinsics "
                             "from --config)"
                       : kind == Kind::kScanner
                           ? "X_FlangeScanner from sweeps over a sphere"
                           : "the scanner's time offset from sweeps both ways over a sharp edge";
    CLI::App* c = calibrate->add_subcommand(NameOf(kind), help);
    auto a = std::make_shared<CalibrationSettings>();
    a->config = hw::DefaultConfigPath().string();
    c->add_option("--config", a->config, "cell configuration (the robot and sensors to use)")
        ->capture_default_str();
    c->add_option("--twin-truth", a->twin_truth,
                  "on the twin: the cell as built (the twin is made from it and the result "
                  "compared with it); default: the configuration itself");
    c->add_option("--from", a->from, "solve a folder recorded earlier; the robot does not move");
    c->add_option("--out", a->out,
                  "where the recording and results go (default out/calibrate/KIND)");
    c->add_option(
        "--write", a->write,
        "the new configuration file (default OUT/cell.calibrated.yaml); never overwritten");
    c->add_option("--seed", a->seed, "the twin sensors' noise")->capture_default_str();
    c->add_option("--target-mm", a->target_mm,
                  "where the target stands, roughly, base frame (mm): the board's centre, the "
                  "sphere's centre or the block's centre")
        ->expected(3);
    c->add_option("--twin-target-offset-mm", a->twin_target_offset_mm,
                  "on the twin: its target stands this far from where --target-mm says (mm), "
                  "as when it was put somewhere else")
        ->expected(3);
    c->add_option("--robot-wait-s", a->robot_wait_s, "how long the KUKA controller has to connect")
        ->capture_default_str();
    if (kind == Kind::kCamera || kind == Kind::kHandEye) {
      c->add_option("--views", a->views, "views to take")
          ->capture_default_str()
          ->check(CLI::Range(1, 200));
      c->add_option("--board-cols", a->board_cols, "the board's inner corners along a row")
          ->capture_default_str();
      c->add_option("--board-rows", a->board_rows, "... and along a column")->capture_default_str();
      c->add_option("--square-mm", a->square_mm, "the board's square size")->capture_default_str();
    }
    if (kind == Kind::kScanner) {
      a->views = 16;
      c->add_option("--sweeps", a->views, "sweeps over the sphere")
          ->capture_default_str()
          ->check(CLI::Range(1, 200));
      c->add_option("--sphere-diameter-mm", a->sphere_diameter_mm, "the sphere's diameter")
          ->capture_default_str();
    }
    c->callback(Guarded(ctx, [&ctx, kind, a] { return Calibrate(ctx, kind, *a); }));
  }
}

}  // namespace binpick::control::internal

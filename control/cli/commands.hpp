// Registration of the `binpick` subcommands (private to control/).
#pragma once

#include <chrono>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace binpick::control::internal {

/// What every subcommand shares: the streams and the exit code it sets.
struct CliContext {
  std::ostream& out;
  std::ostream& err;
  int exit_code = 0;
};

/// Wraps a subcommand's body: binpick exceptions become a message on err and an exit code.
std::function<void()> Guarded(CliContext& ctx, std::function<int()> body);

/// Every numeric option of `app` and its subcommands parsed strictly (hw/numbers.hpp): no NaN or
/// infinity, no empty text, no trailing characters, integers in their type's range, reals within
/// +-1e9. Options with a narrower range add their own check (RealIn, CLI::Range).
void StrictNumbers(CLI::App& app);
/// A real number within [min, max] in `unit`, parsed strictly.
CLI::Validator RealIn(double min, double max, const std::string& unit);
/// After a parse error: "unknown subcommand 'X' of 'binpick robot' (did you mean 'fk'?); the
/// subcommands are ..." when a word of `args` (in order) names no subcommand where one is
/// required; "" otherwise.
std::string UnknownSubcommand(const CLI::App& app, const std::vector<std::string>& args);

void AddConfigCommands(CLI::App& app, CliContext& ctx);
void AddRobotCommands(CLI::App& app, CliContext& ctx);
/// devices, camera grab, scanner grab: the real camera and scanner.
void AddDeviceCommands(CLI::App& app, CliContext& ctx);
/// What this build adds (CMake chooses twin_commands.cpp or cell_commands.cpp): with the twin,
/// scene, scan, clear (twin, KUKA twin, cell) and eval-perception; without it, clear on the cell.
void AddBuildCommands(CLI::App& app, CliContext& ctx);
/// clear in a build without the twin (the cell's devices; --dry-run).
void AddCellClearCommand(CLI::App& app, CliContext& ctx);
/// Commands that need the twin; only in builds with it.
struct PileArgs;
/// --config, --pellets, --seed, --layers of a twin command that makes a pile.
void AddPileOptions(CLI::App& command, PileArgs& args, const std::string& seed_help);
void AddSceneCommand(CLI::App& app, CliContext& ctx);
void AddScanCommand(CLI::App& app, CliContext& ctx);
void AddPerceptionCommands(CLI::App& app, CliContext& ctx);
void AddClearCommand(CLI::App& app, CliContext& ctx);
void AddKrlCommands(CLI::App& app, CliContext& ctx);
/// campaign plan|run|merge: seeded jobs as a manifest, run one at a time, merged into one table.
void AddCampaignCommands(CLI::App& app, CliContext& ctx);
/// detect: perception on a saved scan (no twin needed).
void AddDetectCommand(CLI::App& app, CliContext& ctx);
/// calibrate camera|hand-eye|scanner|time-offset: on the twin (in builds with it) or the cell.
void AddCalibrateCommand(CLI::App& app, CliContext& ctx);
/// ui: the operator's page with the cell idle (cli_ui.hpp).
void AddUiCommand(CLI::App& app, CliContext& ctx);
struct UiArgs;

}  // namespace binpick::control::internal

namespace binpick::hw {
struct CellConfig;
struct Image;
class GigECamera;
class ScanControlScanner;
}  // namespace binpick::hw

namespace binpick::control::internal {

/// binpick clear --dry-run: connects to and checks every configured device without moving the
/// robot (the KUKA controller gets `robot_wait` to connect), prints one line per device and
/// returns kExitOk when all answered, kExitUnreachable otherwise.
int DryRun(CliContext& ctx, const hw::CellConfig& cfg, std::chrono::milliseconds robot_wait);

/// binpick clear on the cell: the KUKA driver, the GigE camera and the scanCONTROL scanner of
/// cfg, the cell controller; report.json and the pictures in `report`. Refuses a configuration
/// that mixes the twin's devices with the cell's, or whose transforms are not calibrated. The
/// controller has `robot_wait` to connect. Ctrl-C stops the run (the robot holds still), as does
/// the operator's page when `ui` asks for one.
int ClearCell(CliContext& ctx, const hw::CellConfig& cfg, const std::string& report,
              std::chrono::milliseconds robot_wait, const UiArgs& ui);

/// `clear`'s --dry-run and --robot-wait-s, in the twin's clear and in a build without the twin.
void AddDryRunOptions(CLI::App& clear, bool& dry_run, double& robot_wait_s);

/// --fusion/--no-fusion: `fusion` set when either is given (both at once is a usage error), left
/// empty otherwise, so the configuration's perception.fusion stands.
void AddFusionFlags(CLI::App& command, std::optional<bool>& fusion, const std::string& what);

}  // namespace binpick::control::internal

#include <ostream>

#include <spdlog/spdlog.h>

#include <binpick/control/cli.hpp>
#include <binpick/hw/errors.hpp>

#include "commands.hpp"

namespace binpick::control {

namespace internal {

std::function<void()> Guarded(CliContext& ctx, std::function<int()> body) {
  return [&ctx, body = std::move(body)] {
    try {
      ctx.exit_code = body();
    } catch (const ConfigError& e) {
      for (const std::string& problem : e.Problems()) ctx.err << problem << "\n";
      if (e.Problems().size() > 1) ctx.err << e.Problems().size() << " problems\n";
      ctx.exit_code = kExitBadConfig;
    } catch (const std::exception& e) {
      ctx.err << "binpick: " << e.what() << "\n";
      ctx.exit_code = kExitFailure;
    }
  };
}

}  // namespace internal

int RunCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  internal::CliContext ctx{out, err};
  CLI::App app{"binpick: controller and digital twin of a bin-picking cell"};
  app.name("binpick");
  app.require_subcommand(1);
  app.footer(
      "Exit codes: 0 ok, 1 failure, 2 bad command line, 3 bad configuration, 4 unreachable.\n"
      "Units on the command line: mm and degrees (KUKA X Y Z A B C, axes A1..A6).");
  std::string log_level = "warn";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  app.parse_complete_callback([&] { spdlog::set_level(spdlog::level::from_str(log_level)); });

  internal::AddConfigCommands(app, ctx);
  internal::AddRobotCommands(app, ctx);
  internal::AddDeviceCommands(app, ctx);
  internal::AddUiCommand(app, ctx);
  internal::AddCalibrateCommand(app, ctx);
  internal::AddKrlCommands(app, ctx);
  internal::AddDetectCommand(app, ctx);
  internal::AddBuildCommands(app, ctx);
  internal::StrictNumbers(app);

  // CLI11 takes the arguments in reverse order.
  std::vector<std::string> reversed(args.rbegin(), args.rend());
  try {
    app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    out << app.help();  // the help of the subcommand that was named, if any
    return kExitOk;
  } catch (const CLI::CallForAllHelp&) {
    out << app.help("", CLI::AppFormatMode::All);
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    const std::string unknown = internal::UnknownSubcommand(app, args);
    err << "binpick: " << (unknown.empty() ? std::string(e.what()) : unknown) << "\n";
    err << "Run with --help for usage.\n";
    return kExitUsage;
  }
  return ctx.exit_code;
}

}  // namespace binpick::control

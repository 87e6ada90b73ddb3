// The operator page's command-line side: the options, the session of one command, and
// `binpick ui` (the cell idle: its devices, a dry run, the last report).
#include "cli_ui.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <thread>
#include <utility>

#include <spdlog/spdlog.h>

#include <binpick/control/cli.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>

#include "commands.hpp"
#include "interrupts.hpp"

namespace binpick::control::internal {

void AddUiOptions(CLI::App& command, UiArgs& a) {
  // Checked as the command line is read: a bad value is a usage error (exit 2), named.
  const auto checked = [](std::function<void(const std::string&)> parse, const char* what) {
    return CLI::Validator(
        [parse](std::string& value) -> std::string {
          try {
            parse(value);
          } catch (const std::exception& e) {
            return e.what();
          }
          return "";
        },
        what);
  };
  CLI::Option* ui =
      command
          .add_option("--ui", a.ui,
                      "serve the operator's page at [ADDRESS:]PORT (ADDRESS 127.0.0.1 unless "
                      "given; any other needs a token; PORT 0 picks a free one)")
          ->check(checked([](const std::string& v) { ParseUiEndpoint(v); }, "[ADDRESS:]PORT"));
  command
      .add_option("--ui-token", a.token,
                  "the page's token (16 characters or more); bound to an address other than "
                  "127.0.0.1 without one, a token is generated and printed")
      ->check(checked([](const std::string& v) { MakeUiAccess("127.0.0.1", v); }, "TOKEN"))
      ->needs(ui);
  command
      .add_flag("--ui-stay", a.stay,
                "keep serving the page after the run, until Ctrl-C (to look at the report)")
      ->needs(ui);
}

std::unique_ptr<UiSession> UiSession::Start(const UiArgs& args, const hw::CellConfig& cfg,
                                            const std::string& mode, std::ostream& err) {
  if (args.ui.empty()) {
    if (!args.token.empty() || args.stay)
      throw Error("--ui-token and --ui-stay need --ui [ADDRESS:]PORT");
    return nullptr;
  }
  std::unique_ptr<UiSession> s(new UiSession());
  s->args_ = args;
  UiServerOptions o;
  o.endpoint = ParseUiEndpoint(args.ui);
  o.access = MakeUiAccess(o.endpoint.address, args.token);
  o.static_root = DefaultUiRoot();
  UiSession* self = s.get();
  o.control = [self](const std::string& name, const std::string& from) {
    return self->Control(name, from);
  };
  UiBridge::Options bo;
  bo.mode = mode;
  s->bridge_ = std::make_unique<UiBridge>(s->hub_, cfg, bo);
  const bool generated = o.access.generated;
  s->server_ = std::make_unique<UiServer>(s->hub_, std::move(o));
  err << "ui: the operator's page at " << s->server_->Url()
      << (generated ? "  (a token was generated: the page needs the whole address)" : "") << "\n"
      << std::flush;
  return s;
}

void UiSession::CloseServer() { server_.reset(); }

UiSession::~UiSession() {
  bridge_.reset();  // its worker's last messages out to the hub
  server_.reset();  // then no more connections or controls
}

void UiSession::Attach(CellController* controller) {
  std::lock_guard lock(mutex_);
  controller_ = controller;
  bridge_->Controller(controller);
}

void UiSession::AddControl(const std::string& name,
                           std::function<UiControlResult(const std::string& from)> run) {
  std::lock_guard lock(mutex_);
  extra_[name] = std::move(run);
}

UiControlResult UiSession::Control(const std::string& name, const std::string& from) {
  spdlog::info("ui: control '{}' from {}", name, from);
  std::lock_guard lock(mutex_);
  if (const auto it = extra_.find(name); it != extra_.end()) return it->second(from);
  if (name != "pause" && name != "resume" && name != "stop")
    return {false, "no such control '" + name + "' (pause, resume, stop" +
                       (extra_.empty() ? std::string(")") : std::string(", dry-run)"))};
  if (!controller_) return {false, "no run is under way"};
  if (name == "pause") {
    if (controller_->PauseRequested()) return {true, "a pause is already asked for"};
    controller_->RequestPause(from);
    return {true, "pausing after the current pick"};
  }
  if (name == "resume") {
    if (!controller_->PauseRequested()) return {false, "not paused"};
    controller_->Resume(from);
    return {true, "resumed"};
  }
  controller_->RequestStop(from);
  return {true, "stopping: the robot holds still"};
}

void UiSession::ServeReport(const nlohmann::json& report, const std::filesystem::path& folder) {
  if (!server_) return;
  std::vector<std::string> names;
  if (report.contains("pictures") && report["pictures"].is_array())
    for (const auto& p : report["pictures"])
      if (p.is_string()) names.push_back(p.get<std::string>());
  names.push_back("report.json");
  server_->ServeOutputs(folder, names);
}

void UiSession::Finish(const ClearReport& r, const nlohmann::json& report,
                       const std::filesystem::path& folder) {
  Attach(nullptr);
  ServeReport(report, folder);
  bridge_->Finished(r, report);
  // The last messages out to the pages that are connected (a page that is not loses nothing
  // but this run's end): the bridge's worker publishes them, the server sends them.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  bridge_->Flush(std::chrono::seconds(2));
  while (std::chrono::steady_clock::now() < deadline && !hub_.Drained())
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

void UiSession::ShowReport(const std::filesystem::path& folder) {
  const std::filesystem::path file = folder / "report.json";
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    bridge_->Line("no earlier report in " + folder.string());
    return;
  }
  try {
    const nlohmann::json report = nlohmann::json::parse(hw::ReadRegularFile(file, 64u << 20));
    ServeReport(report, folder);
    ClearReport r;
    r.cleared = report.value("cleared", false);
    r.stop_reason = report.value("stop_reason", std::string());
    bridge_->Line("the last report: " + file.string());
    bridge_->Finished(r, report);
  } catch (const std::exception& e) {
    bridge_->Line(file.string() + " is not a report: " + e.what());
  }
}

void UiSession::Serve(std::ostream& err, bool always) {
  if (!always && !args_.stay) return;
  err << "ui: serving " << server_->Url() << " until Ctrl-C\n" << std::flush;
  InterruptGuard interrupts([] {});
  while (!interrupts.Interrupted()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  err << "ui: interrupted; the page is no longer served\n";
}

// ---- binpick ui --------------------------------------------------------------------------------

namespace {

struct IdleArgs {
  std::string config = hw::DefaultConfigPath().string();
  std::string report = "out/clear";
  double robot_wait_s = 3.0;
  UiArgs ui;
};

nlohmann::json DevicesJson(const hw::CellConfig& cfg) {
  return {{"robot",
           {{"backend", std::string(hw::ToString(cfg.robot.backend))},
            {"controller_address", cfg.robot.kuka.controller_address},
            {"port", cfg.robot.kuka.port}}},
          {"camera",
           {{"backend", std::string(hw::ToString(cfg.camera.backend))},
            {"address", cfg.camera.basler.address},
            {"serial", cfg.camera.basler.serial}}},
          {"scanner",
           {{"backend", std::string(hw::ToString(cfg.scanner.backend))},
            {"model", cfg.scanner.model},
            {"address", cfg.scanner.scancontrol.address}}}};
}

int Idle(CliContext& ctx, const IdleArgs& a) {
  const hw::CellConfig cfg = hw::LoadCellConfig(a.config);
  UiArgs ui = a.ui;
  if (ui.ui.empty()) ui.ui = "127.0.0.1:8080";
  std::unique_ptr<UiSession> session = UiSession::Start(ui, cfg, "idle", ctx.err);
  UiBridge& bridge = session->Bridge();
  // The dry run on a thread of its own, one at a time; its lines go to the page.
  struct DryRunState {
    std::mutex mutex;
    std::thread thread;
    bool running = false;
    bool closing = false;  // the command ends: no more dry runs
    int runs = 0;
    nlohmann::json last = nullptr;
  };
  auto dry = std::make_shared<DryRunState>();
  const auto publish = [&bridge, &cfg, dry] {
    nlohmann::json idle = {{"devices", DevicesJson(cfg)}};
    {
      std::lock_guard lock(dry->mutex);
      idle["dry_run"] = {{"running", dry->running}, {"runs", dry->runs}, {"last", dry->last}};
    }
    bridge.Idle(idle);
  };
  publish();
  const auto wait = std::chrono::milliseconds(std::lround(a.robot_wait_s * 1e3));
  session->AddControl("dry-run", [&bridge, &cfg, dry, publish, wait](const std::string& from) {
    std::thread ended;
    {
      std::lock_guard lock(dry->mutex);
      if (dry->running) return UiControlResult{false, "a dry run is under way"};
      if (dry->closing) return UiControlResult{false, "binpick ui is ending"};
      ended = std::move(dry->thread);  // the last one, done: joined without the lock
      dry->running = true;
      ++dry->runs;
    }
    if (ended.joinable()) ended.join();
    bridge.Line("dry run requested from " + from);
    spdlog::info("ui: dry run requested from {}", from);
    std::thread run_thread([&bridge, &cfg, dry, publish, wait] {
      std::ostringstream out, err;
      CliContext run{out, err};
      int code = kExitFailure;
      try {
        code = DryRun(run, cfg, wait);
      } catch (const std::exception& e) {
        err << "dry run: " << e.what() << "\n";
      }
      std::istringstream lines(out.str() + err.str());
      std::vector<std::string> all;
      for (std::string line; std::getline(lines, line);) {
        bridge.Line("dry run: " + line);
        all.push_back(line);
      }
      {
        std::lock_guard lock(dry->mutex);
        dry->running = false;
        dry->last = {{"exit_code", code}, {"ok", code == kExitOk}, {"lines", all}};
      }
      bridge.Line(code == kExitOk ? "dry run: every device answered"
                                  : "dry run: not every device answered (exit code " +
                                        std::to_string(code) + ")");
      publish();
    });
    {
      std::lock_guard lock(dry->mutex);
      dry->thread = std::move(run_thread);
    }
    publish();
    return UiControlResult{true, "dry run started"};
  });
  session->ShowReport(a.report);
  bridge.Line("the cell idle: " + cfg.source.string());
  session->Serve(ctx.err, true);
  // No more controls (one under way finishes, its dry run started), then the dry run (which
  // writes to the page's bridge) ends, then the page.
  session->CloseServer();
  std::thread last;
  {
    std::lock_guard lock(dry->mutex);
    dry->closing = true;
    last = std::move(dry->thread);
  }
  if (last.joinable()) last.join();
  session.reset();
  return kExitOk;
}

}  // namespace

void AddUiCommand(CLI::App& app, CliContext& ctx) {
  auto a = std::make_shared<IdleArgs>();
  CLI::App* ui = app.add_subcommand(
      "ui",
      "The operator's page with the cell idle: its devices, a dry run, the last report; until "
      "Ctrl-C");
  ui->add_option("--config", a->config, "cell configuration (YAML)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  ui->add_option("--report", a->report, "the folder of the last clearing's report.json")
      ->capture_default_str();
  ui->add_option("--robot-wait-s", a->robot_wait_s,
                 "a dry run's wait for the KUKA controller to connect, s")
      ->check(RealIn(0.1, 600, "s"))
      ->capture_default_str();
  AddUiOptions(*ui, a->ui);
  ui->callback(Guarded(ctx, [&ctx, a] { return Idle(ctx, *a); }));
}

}  // namespace binpick::control::internal

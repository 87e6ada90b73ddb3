// The operator page on the command line: --ui [ADDRESS:]PORT, --ui-token and --ui-stay on the
// commands that run the cell (clear on the twin, the KUKA twin and the cell), and `binpick ui`
// (the cell idle). A UiSession is the hub, the server and the bridge of one command, and routes
// the page's controls to the running controller.
#pragma once

#include <filesystem>
#include <functional>
#include <iosfwd>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <binpick/control/cell_controller.hpp>
#include <binpick/hw/cell_config.hpp>

#include "commands.hpp"
#include "ui_bridge.hpp"
#include "ui_hub.hpp"
#include "ui_server.hpp"

namespace binpick::control::internal {

struct UiArgs {
  std::string ui;     // [ADDRESS:]PORT; "" for no page
  std::string token;  // --ui-token
  bool stay = false;  // keep serving after the run, until Ctrl-C
};
void AddUiOptions(CLI::App& command, UiArgs& args);

class UiSession {
 public:
  /// nullptr when --ui was not given. binpick::Error for a bad --ui or --ui-token, or an address
  /// it cannot listen on. Prints the page's address (with the token when one is needed) on `err`.
  static std::unique_ptr<UiSession> Start(const UiArgs& args, const hw::CellConfig& cfg,
                                          const std::string& mode, std::ostream& err);
  ~UiSession();

  UiBridge& Bridge() { return *bridge_; }
  std::uint16_t Port() const { return server_->Port(); }
  /// The controller the page's pause, resume and stop go to (nullptr: none runs).
  void Attach(CellController* controller);
  /// Another control of the page (the idle page's dry run): `run(from)` on the server's thread.
  void AddControl(const std::string& name,
                  std::function<UiControlResult(const std::string& from)> run);
  /// The run ended: the page gets the report, and its pictures from `folder`; then up to 3 s for
  /// the connected pages to take every message.
  void Finish(const ClearReport& r, const nlohmann::json& report,
              const std::filesystem::path& folder);
  /// The last run's report (and pictures) on the page, from `folder`/report.json if it is there.
  void ShowReport(const std::filesystem::path& folder);
  /// With --ui-stay (or always, for `binpick ui`): serves until Ctrl-C or SIGTERM.
  void Serve(std::ostream& err, bool always = false);
  /// No more connections or controls: the server's thread ends (a control under way finishes
  /// first). The bridge stays until the session goes.
  void CloseServer();

 private:
  UiSession() = default;
  UiControlResult Control(const std::string& name, const std::string& from);
  /// The report's pictures and report.json itself served from `folder`.
  void ServeReport(const nlohmann::json& report, const std::filesystem::path& folder);

  UiArgs args_;
  UiHub hub_;
  std::unique_ptr<UiBridge> bridge_;
  std::unique_ptr<UiServer> server_;
  std::mutex mutex_;
  CellController* controller_ = nullptr;
  std::map<std::string, std::function<UiControlResult(const std::string&)>> extra_;
};

/// While it lives, the page's controls go to `controller` and the page shows its pause state;
/// whatever ends the scope (an exception too), they no longer do once it is gone. No-op for a
/// null session.
class UiAttached {
 public:
  UiAttached(UiSession* session, CellController& controller) : session_(session) {
    if (session_) session_->Attach(&controller);
  }
  ~UiAttached() {
    if (session_) session_->Attach(nullptr);
  }
  UiAttached(const UiAttached&) = delete;
  UiAttached& operator=(const UiAttached&) = delete;

 private:
  UiSession* session_;
};

/// While it lives, the page's arm follows `robot`; declare it after the robot's owner, so that it
/// goes first. No-op for a null session.
class UiFollowing {
 public:
  UiFollowing(UiSession* session, hw::Robot& robot) : session_(session) {
    if (session_) session_->Bridge().FollowRobot(&robot);
  }
  ~UiFollowing() {
    if (session_) session_->Bridge().FollowRobot(nullptr);
  }
  UiFollowing(const UiFollowing&) = delete;
  UiFollowing& operator=(const UiFollowing&) = delete;

 private:
  UiSession* session_;
};

/// binpick ui --config FILE: the cell idle on the page (its devices, a dry run, the last report).
void AddUiCommand(CLI::App& app, CliContext& ctx);

}  // namespace binpick::control::internal

// The operator page's web server: HTTP for the page's files and a few JSON resources, and a
// WebSocket that streams the hub's messages (ui_hub.hpp) and takes the page's controls. Built on
// Boost.Beast (Debian's libboost-dev), one I/O thread of its own; Beast's headers stay in
// ui_server.cpp. Private to control/.
//
//   GET  /, /app.js, /app.css ...   the page (files of the static folder)
//   GET  /api/snapshot              the latest JSON message of every topic, in one object
//   GET  /api/output/NAME           one of the finished run's pictures (names the report lists)
//   POST /api/control/NAME          pause | resume | stop | dry-run; needs "X-Binpick-Control: 1"
//   GET  /ws                        WebSocket: every topic's messages; {"control": NAME} to send
//
// With a token (ui_hub.hpp: UiAccess) every request and the upgrade must offer it, else 401;
// without one, a request must name this machine's loopback as its Host (127.0.0.1:PORT or
// localhost:PORT), else 403, so that a site whose name was made to resolve to 127.0.0.1 (DNS
// rebinding) gets nothing. A WebSocket upgrade from a page of another origin is refused (403), as
// is a control posted without the header (which a page of another origin cannot add without the
// server's consent).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "ui_hub.hpp"

namespace binpick::control::internal {

struct UiControlResult {
  bool ok = false;
  std::string message;  // what was done, or why not
};

struct UiServerOptions {
  UiEndpoint endpoint;
  UiAccess access;
  std::filesystem::path static_root;  // the built front end (index.html, app.js, ...)
  /// A control from the page: its name and who sent it ("the web page at 127.0.0.1:51234").
  /// Called on the server's thread; must not block for long.
  std::function<UiControlResult(const std::string& name, const std::string& from)> control;
};

class UiServer {
 public:
  /// Listens at once; binpick::Error naming the address when it cannot (in use, not this host's).
  UiServer(UiHub& hub, UiServerOptions options);
  ~UiServer();  // closes every connection and joins the server's thread
  UiServer(const UiServer&) = delete;
  UiServer& operator=(const UiServer&) = delete;

  std::uint16_t Port() const;
  /// The page's address, with the token when one is needed.
  std::string Url() const;
  /// The finished run's pictures, served at /api/output/NAME: only these names, from `folder`.
  void ServeOutputs(const std::filesystem::path& folder, std::vector<std::string> names);

  struct Counters {
    std::uint64_t requests = 0;
    std::uint64_t refused = 0;  // 401 / 403
    std::uint64_t websockets = 0;
  };
  Counters GetCounters() const;

  struct Impl;  // ui_server.cpp's (its connections hold it)

 private:
  std::shared_ptr<Impl> impl_;
};

/// Where the built front end is: $BINPICK_UI_DIR, else the folder `ui` beside the running binary.
std::filesystem::path DefaultUiRoot();

}  // namespace binpick::control::internal

// The operator page's data, between the cell and the web server (ui_server.hpp): what the cell
// publishes, kept as the latest state of each topic and handed to every connected page. Nothing
// here knows HTTP; private to control/.
//
// Every topic's message is a whole state (the counters, the last scan, the last image, the log's
// tail), never a delta, so that a page may miss any of them: a client that has not taken a topic's
// last message when a newer one comes gets the newer in its place (the older is dropped and
// counted). A client's queue therefore holds at most one message a topic, and a slow or absent
// browser costs the cell nothing but the replacement. Publish() takes one mutex, held for the
// queue operations only (no I/O, no encoding, no waiting for a client), and then calls the
// clients' wake-ups, which only post to the server's thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace binpick::control::internal {

struct UiFrame {
  std::string topic;
  /// What goes on the wire: {"topic": T, "data": payload} for JSON, the payload itself for a
  /// binary frame (which names itself by its first four bytes).
  std::shared_ptr<const std::string> data;
  std::shared_ptr<const std::string> payload;
  bool binary = false;
};
/// JSON as the page gets it: text that is not UTF-8 (a path, a device's answer) replaced, not
/// thrown over.
std::string DumpJson(const nlohmann::json& j);
/// A topic's frame of `payload` (JSON text or binary).
UiFrame MakeUiFrame(const std::string& topic, std::string payload, bool binary);

class UiHub {
 public:
  using ClientId = std::uint64_t;

  /// Publishes `data` as the latest message of `topic`: kept for pages that connect later, and
  /// queued for every connected page (replacing what it has not taken of that topic yet).
  void Publish(const std::string& topic, std::string data, bool binary = false);
  /// The same, to one client only and not kept (the answer to its control).
  void SendTo(ClientId client, const std::string& topic, std::string data);

  /// A page connects: its queue starts with the latest message of every topic. `wake` is called
  /// (from the publishing thread, without the hub's lock) whenever the client has a new message;
  /// it must not block.
  ClientId Join(std::function<void()> wake);
  void Leave(ClientId client);
  /// The client's oldest pending message, if any; the client is then sending it until Sent().
  bool Take(ClientId client, UiFrame* frame);
  void Sent(ClientId client);

  /// The latest JSON message of every topic, as one JSON object text {"topic": message, ...}.
  std::string SnapshotJson() const;
  /// The latest message of a topic ("" when there is none).
  std::string Latest(const std::string& topic) const;

  /// Every connected client has taken every message and sent the last it took.
  bool Drained() const;

  struct Stats {
    std::uint64_t published = 0;
    std::uint64_t delivered = 0;   // taken by a client
    std::uint64_t superseded = 0;  // replaced by a newer one before a client took it
    std::size_t clients = 0;
  };
  Stats GetStats() const;

 private:
  struct Client {
    std::vector<UiFrame> queue;  // at most one frame a topic, oldest first
    std::function<void()> wake;
    bool sending = false;  // a frame taken, its write not done
  };
  void Enqueue(Client& c, const UiFrame& f);

  mutable std::mutex mutex_;
  std::map<std::string, UiFrame> latest_;
  std::vector<std::string> order_;  // topics in the order they were first published
  std::map<ClientId, Client> clients_;
  ClientId next_id_ = 1;
  Stats stats_;
};

// ---- Access ------------------------------------------------------------------------------------

/// Who may use the page. Bound to 127.0.0.1 (the default), no token is asked unless one is given;
/// bound to any other address (another loopback address included) a token is required on every
/// request and on the WebSocket upgrade: the one given (--ui-token) or one generated at start.
struct UiAccess {
  std::string token;  // "" when none is required
  bool generated = false;
  bool Required() const { return !token.empty(); }
};
/// `given`: the --ui-token ("" for none); refused (binpick::Error naming it) when shorter than 16
/// characters or not printable ASCII without spaces.
UiAccess MakeUiAccess(std::string_view address, std::string_view given);
/// A random token of 32 hex digits (std::random_device).
std::string NewUiToken();
/// Compares in time independent of where they differ.
bool SameToken(std::string_view expected, std::string_view offered);
/// The token a request offers: "Authorization: Bearer T", else the target's query "token=T",
/// else the cookie "binpick_token=T"; "" when none.
std::string OfferedToken(std::string_view target, std::string_view authorization,
                         std::string_view cookie);

/// "[ADDRESS:]PORT" as --ui takes it: an IPv4 address (default 127.0.0.1) and a port 0..65535
/// (0: a free one). binpick::Error naming the value when it is not.
struct UiEndpoint {
  std::string address = "127.0.0.1";
  std::uint16_t port = 0;
};
UiEndpoint ParseUiEndpoint(std::string_view text);

/// A path in a request's target without its query, "" when it is not one the server would serve
/// (no "..", no backslash, no NUL, starting with '/').
std::string SafeTargetPath(std::string_view target);

}  // namespace binpick::control::internal

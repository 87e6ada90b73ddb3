// The operator page's server on loopback, with a Beast client: the page's files, the token on
// every request and on the WebSocket upgrade, the other origin's page refused, the controls and
// who sent them, and a client that never reads costing the publisher nothing.
#include "ui_server.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "ui_hub.hpp"

namespace binpick::control::internal {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

std::filesystem::path StaticDir() {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("binpick_ui_server_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "index.html") << "<!doctype html><title>binpick</title>";
  std::ofstream(dir / "app.js") << "console.log(1);";
  std::ofstream(dir.parent_path() / "binpick_ui_secret.txt") << "secret";
  return dir;
}

struct Reply {
  int status = 0;
  std::string body;
  std::string cookie;
  std::string type;
};

Reply Request(const std::string& address, std::uint16_t port, http::verb verb,
              const std::string& target,
              const std::vector<std::pair<std::string, std::string>>& headers = {}) {
  asio::io_context ioc;
  tcp::socket socket(ioc);
  socket.connect({asio::ip::make_address(address), port});
  http::request<http::string_body> req{verb, target, 11};
  req.set(http::field::host, address + ":" + std::to_string(port));
  for (const auto& [k, v] : headers) req.set(k, v);
  req.prepare_payload();
  http::write(socket, req);
  beast::flat_buffer buffer;
  http::response<http::string_body> res;
  http::read(socket, buffer, res);
  return {static_cast<int>(res.result_int()), res.body(), std::string(res[http::field::set_cookie]),
          std::string(res[http::field::content_type])};
}

// The headers of a WebSocket upgrade (RFC 6455's example key).
std::vector<std::pair<std::string, std::string>> Upgrade() {
  return {{"Connection", "Upgrade"},
          {"Upgrade", "websocket"},
          {"Sec-WebSocket-Version", "13"},
          {"Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="}};
}

struct Controls {
  std::mutex mutex;
  std::vector<std::pair<std::string, std::string>> calls;
};

UiServerOptions Options(const std::string& address, const std::string& token, Controls& c) {
  UiServerOptions o;
  o.endpoint = {address, 0};
  o.access = MakeUiAccess(address, token);
  o.static_root = StaticDir();
  o.control = [&c](const std::string& name, const std::string& from) {
    std::lock_guard lock(c.mutex);
    c.calls.emplace_back(name, from);
    return UiControlResult{name == "stop", name == "stop" ? "stopping" : "no such control"};
  };
  return o;
}

TEST(UiServer, ServesThePageAndTheSnapshotAndNothingOutsideItsFolder) {
  UiHub hub;
  hub.Publish("state", R"({"state":"scan"})");
  Controls controls;
  UiServer server(hub, Options("127.0.0.1", "", controls));
  const std::uint16_t port = server.Port();
  ASSERT_NE(port, 0);
  EXPECT_EQ(server.Url(), "http://127.0.0.1:" + std::to_string(port) + "/");
  Reply r = Request("127.0.0.1", port, http::verb::get, "/");
  EXPECT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("<title>binpick</title>"), std::string::npos);
  EXPECT_EQ(r.type, "text/html; charset=utf-8");
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/app.js").type,
            "text/javascript; charset=utf-8");
  r = Request("127.0.0.1", port, http::verb::get, "/api/snapshot");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(nlohmann::json::parse(r.body)["state"]["state"], "scan");
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/../binpick_ui_secret.txt").status, 400);
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/%2e%2e/binpick_ui_secret.txt").status,
            400);
  // An empty segment would make the rest an absolute path of its own.
  const std::string secret = (StaticDir().parent_path() / "binpick_ui_secret.txt").string();
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/" + secret).status, 400);
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/./" + secret).status, 400);
  // Bytes that are not UTF-8 in the path: answered (the error's JSON replaces them).
  const int odd = Request("127.0.0.1", port, http::verb::get, "/x\xff").status;
  EXPECT_TRUE(odd == 404 || odd == 400) << odd;
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/nothing.js").status, 404);
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/api/output/report.json").status, 404);
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::delete_, "/").status, 405);
  // Without a token, only this machine's own name for it (DNS rebinding gets nothing).
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/api/snapshot",
                    {{"Host", "attacker.example:" + std::to_string(port)}})
                .status,
            403);
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/",
                    {{"Host", "localhost:" + std::to_string(port)}})
                .status,
            200);
  auto rebound = Upgrade();
  rebound.emplace_back("Host", "attacker.example:" + std::to_string(port));
  rebound.emplace_back("Origin", "http://attacker.example:" + std::to_string(port));
  EXPECT_EQ(Request("127.0.0.1", port, http::verb::get, "/ws", rebound).status, 403);
}

TEST(UiServer, BoundElsewhereEveryRequestAndTheUpgradeNeedTheToken) {
  UiHub hub;
  Controls controls;
  UiServer server(hub, Options("127.0.0.2", "", controls));
  const std::uint16_t port = server.Port();
  const std::string url = server.Url();
  const std::string token = url.substr(url.find("?token=") + 7);
  ASSERT_EQ(token.size(), 32u);
  EXPECT_EQ(Request("127.0.0.2", port, http::verb::get, "/").status, 401);
  EXPECT_EQ(Request("127.0.0.2", port, http::verb::get, "/app.js").status, 401);
  EXPECT_EQ(Request("127.0.0.2", port, http::verb::get, "/api/snapshot").status, 401);
  EXPECT_EQ(Request("127.0.0.2", port, http::verb::get, "/?token=" + token.substr(1)).status, 401);
  EXPECT_EQ(Request("127.0.0.2", port, http::verb::post, "/api/control/stop",
                    {{"X-Binpick-Control", "1"}})
                .status,
            401);
  {
    std::lock_guard lock(controls.mutex);
    EXPECT_TRUE(controls.calls.empty());  // refused before any control ran
  }
  const Reply page = Request("127.0.0.2", port, http::verb::get, "/?token=" + token);
  EXPECT_EQ(page.status, 200);
  EXPECT_NE(page.cookie.find("binpick_token=" + token), std::string::npos);
  EXPECT_EQ(
      Request("127.0.0.2", port, http::verb::get, "/app.js", {{"Cookie", "binpick_token=" + token}})
          .status,
      200);
  EXPECT_EQ(Request("127.0.0.2", port, http::verb::get, "/api/snapshot",
                    {{"Authorization", "Bearer " + token}})
                .status,
            200);

  // The upgrade without the token: refused with 401, no socket.
  asio::io_context ioc;
  websocket::stream<tcp::socket> ws(ioc);
  ws.next_layer().connect({asio::ip::make_address("127.0.0.2"), port});
  beast::error_code ec;
  websocket::response_type res;
  ws.handshake(res, "127.0.0.2:" + std::to_string(port), "/ws", ec);
  EXPECT_TRUE(ec);
  // ... and its status, as a browser sees it.
  EXPECT_EQ(Request("127.0.0.2", port, http::verb::get, "/ws", Upgrade()).status, 401);
  auto with_token = Upgrade();
  with_token.emplace_back("Authorization", "Bearer " + token);
  EXPECT_EQ(Request("127.0.0.2", port, http::verb::get, "/ws", with_token).status, 101);
  EXPECT_GE(server.GetCounters().refused, 7u);
}

TEST(UiServer, TheSocketStreamsTheTopicsAndTakesControlsNamingWhoSentThem) {
  UiHub hub;
  hub.Publish("cell", R"({"mode":"twin"})");
  Controls controls;
  UiServer server(hub, Options("127.0.0.1", "", controls));
  asio::io_context ioc;
  websocket::stream<tcp::socket> ws(ioc);
  ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), server.Port()});
  ws.handshake("127.0.0.1:" + std::to_string(server.Port()), "/ws");
  beast::flat_buffer buffer;
  ws.read(buffer);
  nlohmann::json m = nlohmann::json::parse(beast::buffers_to_string(buffer.data()));
  EXPECT_EQ(m["topic"], "cell");
  EXPECT_EQ(m["data"]["mode"], "twin");
  buffer.consume(buffer.size());
  hub.Publish("state", R"({"state":"pick"})");
  ws.read(buffer);
  m = nlohmann::json::parse(beast::buffers_to_string(buffer.data()));
  EXPECT_EQ(m["topic"], "state");
  buffer.consume(buffer.size());

  ws.write(asio::buffer(std::string(R"({"control":"stop"})")));
  ws.read(buffer);
  m = nlohmann::json::parse(beast::buffers_to_string(buffer.data()));
  EXPECT_EQ(m["topic"], "ack");
  EXPECT_EQ(m["data"]["control"], "stop");
  EXPECT_EQ(m["data"]["ok"], true);
  buffer.consume(buffer.size());
  ws.write(asio::buffer(std::string("not json")));
  ws.read(buffer);
  m = nlohmann::json::parse(beast::buffers_to_string(buffer.data()));
  EXPECT_EQ(m["data"]["ok"], false);
  EXPECT_NE(m["data"]["message"].get<std::string>().find("not a control"), std::string::npos);
  {
    std::lock_guard lock(controls.mutex);
    ASSERT_EQ(controls.calls.size(), 1u);
    EXPECT_EQ(controls.calls[0].first, "stop");
    EXPECT_EQ(controls.calls[0].second.rfind("the web page at 127.0.0.1:", 0), 0u)
        << controls.calls[0].second;
  }
  // Posted controls need the header a page of another origin cannot add.
  EXPECT_EQ(Request("127.0.0.1", server.Port(), http::verb::post, "/api/control/stop").status, 403);
  EXPECT_EQ(Request("127.0.0.1", server.Port(), http::verb::post, "/api/control/stop",
                    {{"X-Binpick-Control", "1"}})
                .status,
            200);
  EXPECT_EQ(Request("127.0.0.1", server.Port(), http::verb::post, "/api/control/dance",
                    {{"X-Binpick-Control", "1"}})
                .status,
            409);
}

TEST(UiServer, ASocketFromAPageOfAnotherOriginIsRefused) {
  UiHub hub;
  Controls controls;
  UiServer server(hub, Options("127.0.0.1", "", controls));
  asio::io_context ioc;
  websocket::stream<tcp::socket> ws(ioc);
  ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), server.Port()});
  ws.set_option(websocket::stream_base::decorator(
      [](websocket::request_type& req) { req.set(http::field::origin, "http://evil.example"); }));
  beast::error_code ec;
  websocket::response_type res;
  ws.handshake(res, "127.0.0.1:" + std::to_string(server.Port()), "/ws", ec);
  EXPECT_TRUE(ec);
  auto other = Upgrade();
  other.emplace_back("Origin", "http://evil.example");
  EXPECT_EQ(Request("127.0.0.1", server.Port(), http::verb::get, "/ws", other).status, 403);
  auto same = Upgrade();
  same.emplace_back("Origin", "http://127.0.0.1:" + std::to_string(server.Port()));
  EXPECT_EQ(Request("127.0.0.1", server.Port(), http::verb::get, "/ws", same).status, 101);
}

TEST(UiServer, AClientThatNeverReadsDoesNotHoldUpThePublisher) {
  UiHub hub;
  Controls controls;
  UiServer server(hub, Options("127.0.0.1", "", controls));
  asio::io_context ioc;
  websocket::stream<tcp::socket> ws(ioc);
  ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), server.Port()});
  ws.handshake("127.0.0.1:" + std::to_string(server.Port()), "/ws");
  // 400 MB offered to a client that reads nothing: the socket's buffers fill within a few MB,
  // the rest is superseded in its queue (one message a topic), and every Publish returns.
  const std::string big(1 << 20, 'x');
  for (int i = 0; i < 400; ++i) hub.Publish("cloud", big, true);
  const UiHub::Stats s = hub.GetStats();
  EXPECT_EQ(s.published, 400u);
  EXPECT_GT(s.superseded, 300u);
  EXPECT_LE(s.delivered, 100u);
}

TEST(UiServer, AnAddressItCannotListenOnIsAnErrorNamingIt) {
  UiHub hub;
  Controls controls;
  UiServerOptions o = Options("127.0.0.1", "", controls);
  UiServer first(hub, o);
  o.endpoint.port = first.Port();
  try {
    UiServer second(hub, o);
    ADD_FAILURE() << "a second server on the same port";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(first.Port())),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace binpick::control::internal

#include "ui_server.hpp"

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <utility>

#include <boost/asio/dispatch.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <binpick/hw/errors.hpp>

namespace binpick::control::internal {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

namespace {

constexpr std::size_t kMaxRequestBody = 4096;       // controls only; no uploads
constexpr std::size_t kMaxWebSocketMessage = 4096;  // {"control": "stop"}
constexpr std::size_t kMaxStaticFile = 64u << 20;   // the bundle is well below
constexpr auto kIdleTimeout = std::chrono::seconds(30);
constexpr std::size_t kMaxConnections = 64;  // pages and their requests; more are closed at once

std::string ContentType(const std::filesystem::path& p) {
  const std::string ext = p.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".png") return "image/png";
  if (ext == ".json") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".ply") return "application/octet-stream";
  return "application/octet-stream";
}

// A regular file's bytes, "" with *ok false when it is not one or is too large.
std::string ReadServedFile(const std::filesystem::path& file, bool* ok) {
  *ok = false;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) return "";
  const auto size = std::filesystem::file_size(file, ec);
  if (ec || size > kMaxStaticFile) return "";
  std::ifstream in(file, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (!in && !in.eof()) return "";
  *ok = true;
  return bytes.str();
}

// A connection the server can end when it closes.
class Connection {
 public:
  virtual ~Connection() = default;
  virtual void Abort() = 0;  // on the server's thread
};

}  // namespace

struct UiServer::Impl : std::enable_shared_from_this<UiServer::Impl> {
  UiHub& hub;
  UiServerOptions options;
  asio::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  std::thread thread;
  std::atomic<std::uint64_t> requests{0}, refused{0}, websockets{0};
  std::mutex outputs_mutex;
  std::filesystem::path outputs_folder;
  std::set<std::string> outputs;
  std::atomic<bool> stopping{false};
  std::vector<std::weak_ptr<Connection>> connections;  // the server's thread only
  std::set<UiHub::ClientId> clients;  // joined to the hub, the server's thread only

  Impl(UiHub& h, UiServerOptions o) : hub(h), options(std::move(o)) {}

  void Track(const std::shared_ptr<Connection>& c) {
    std::erase_if(connections, [](const std::weak_ptr<Connection>& w) { return w.expired(); });
    connections.push_back(c);
  }
  void AbortAll() {
    beast::error_code ec;
    acceptor.close(ec);
    for (const std::weak_ptr<Connection>& w : connections)
      if (auto c = w.lock()) c->Abort();
    connections.clear();
  }

  void Listen() {
    beast::error_code ec;
    const asio::ip::address address = asio::ip::make_address(options.endpoint.address, ec);
    if (ec) throw Error("--ui: '" + options.endpoint.address + "' is not an address");
    const tcp::endpoint at(address, options.endpoint.port);
    acceptor.open(at.protocol(), ec);
    if (!ec) acceptor.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor.bind(at, ec);
    if (!ec) acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec)
      throw Error("--ui: cannot listen on " + options.endpoint.address + ":" +
                  std::to_string(options.endpoint.port) + ": " + ec.message());
  }

  void Accept();
  bool Authorised(const http::request<http::string_body>& req) const {
    if (!options.access.Required()) return true;
    const std::string offered = OfferedToken(
        std::string_view(req.target().data(), req.target().size()),
        std::string_view(req[http::field::authorization].data(),
                         req[http::field::authorization].size()),
        std::string_view(req[http::field::cookie].data(), req[http::field::cookie].size()));
    return SameToken(options.access.token, offered);
  }
  http::response<http::string_body> Handle(const http::request<http::string_body>& req,
                                           const std::string& from);
  // With a token the token decides; without one, only this machine's own loopback name.
  bool access_ok_host(const http::request<http::string_body>& req) const;
  std::string OutputFile(const std::string& name, bool* ok) {
    std::lock_guard lock(outputs_mutex);
    *ok = false;
    if (outputs.count(name) == 0) return "";
    return ReadServedFile(outputs_folder / name, ok);
  }
};

namespace {

using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

Response MakeResponse(const Request& req, http::status status, std::string body,
                      const std::string& type) {
  Response res{status, req.version()};
  res.set(http::field::server, "binpick");
  res.set(http::field::content_type, type);
  res.set(http::field::cache_control, "no-store");
  res.set("X-Content-Type-Options", "nosniff");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

Response JsonError(const Request& req, http::status status, const std::string& why) {
  return MakeResponse(req, status, DumpJson(nlohmann::json{{"error", why}}) + "\n",
                      "application/json");
}

std::string Peer(const tcp::socket& socket) {
  beast::error_code ec;
  const tcp::endpoint e = socket.remote_endpoint(ec);
  if (ec) return "the web page (peer unknown)";
  return "the web page at " + e.address().to_string() + ":" + std::to_string(e.port());
}

// Without a token the server is for this machine's own browser: the Host a request names must be
// this machine's loopback, so that a page of another site whose name was made to resolve to
// 127.0.0.1 (DNS rebinding) cannot reach it.
bool LoopbackHost(const Request& req, std::uint16_t port) {
  const std::string host(req[http::field::host]);
  const std::string p = ":" + std::to_string(port);
  return host == "127.0.0.1" + p || host == "localhost" + p;
}

// The page's own origin ("http://HOST") or none: a WebSocket from another is refused.
bool SameOrigin(const Request& req) {
  const auto origin = req[http::field::origin];
  if (origin.empty()) return true;  // not a browser page (a tool, a test)
  const std::string expected = "http://" + std::string(req[http::field::host]);
  return std::string(origin) == expected;
}

// ---- A WebSocket: the hub's messages out, controls in -----------------------------------------

class WsSession : public Connection, public std::enable_shared_from_this<WsSession> {
 public:
  void Abort() override {
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().close(ec);
    Close();
  }

  WsSession(std::shared_ptr<UiServer::Impl> server, tcp::socket&& socket, std::string from)
      : server_(std::move(server)), ws_(std::move(socket)), from_(std::move(from)) {}

  void Run(Request req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(kMaxWebSocketMessage);
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, "binpick"); }));
    ws_.async_accept(req, beast::bind_front_handler(&WsSession::OnAccept, shared_from_this()));
  }

 private:
  void OnAccept(beast::error_code ec) {
    if (ec || closed_) return;  // (aborted by the server's end while the handshake went out)
    ++server_->websockets;
    std::weak_ptr<WsSession> weak = shared_from_this();
    auto executor = ws_.get_executor();
    id_ = server_->hub.Join([weak, executor] {
      asio::post(executor, [weak] {
        if (auto self = weak.lock()) self->Pump();
      });
    });
    joined_ = true;
    server_->clients.insert(id_);
    Read();
  }

  void Pump() {
    if (writing_ || closed_) return;
    if (!server_->hub.Take(id_, &frame_)) return;
    writing_ = true;
    ws_.binary(frame_.binary);
    ws_.async_write(asio::buffer(*frame_.data),
                    beast::bind_front_handler(&WsSession::OnWrite, shared_from_this()));
  }

  void OnWrite(beast::error_code ec, std::size_t) {
    writing_ = false;
    frame_ = {};
    server_->hub.Sent(id_);
    if (ec) return Close();
    Pump();
  }

  void Read() {
    ws_.async_read(in_, beast::bind_front_handler(&WsSession::OnRead, shared_from_this()));
  }

  void OnRead(beast::error_code ec, std::size_t) {
    if (ec) return Close();
    const std::string text = beast::buffers_to_string(in_.data());
    in_.consume(in_.size());
    nlohmann::json answer = {{"control", ""}, {"ok", false}};
    try {
      const nlohmann::json msg = nlohmann::json::parse(text);
      if (!msg.is_object() || !msg.contains("control") || !msg["control"].is_string())
        throw std::runtime_error("expected {\"control\": NAME}");
      const std::string name = msg["control"];
      answer["control"] = name;
      const UiControlResult r = server_->options.control
                                    ? server_->options.control(name, from_)
                                    : UiControlResult{false, "this page has no controls"};
      answer["ok"] = r.ok;
      answer["message"] = r.message;
    } catch (const std::exception& e) {
      answer["message"] = std::string("not a control: ") + e.what();
    }
    server_->hub.SendTo(id_, "ack", DumpJson(answer));
    Read();
  }

  void Close() {
    if (closed_) return;
    closed_ = true;
    if (joined_) {
      server_->hub.Leave(id_);
      server_->clients.erase(id_);
    }
  }

 public:
  ~WsSession() {
    if (joined_ && !closed_) server_->hub.Leave(id_);
  }

 private:
  std::shared_ptr<UiServer::Impl> server_;
  websocket::stream<beast::tcp_stream> ws_;
  std::string from_;
  beast::flat_buffer in_;
  UiHub::ClientId id_ = 0;
  bool joined_ = false;
  bool writing_ = false;
  bool closed_ = false;
  UiFrame frame_;
};

// ---- An HTTP connection ------------------------------------------------------------------------

class HttpSession : public Connection, public std::enable_shared_from_this<HttpSession> {
 public:
  void Abort() override {
    beast::error_code ec;
    stream_.socket().close(ec);
  }

  HttpSession(std::shared_ptr<UiServer::Impl> server, tcp::socket&& socket)
      : server_(std::move(server)), stream_(std::move(socket)) {}

  void Run() {
    asio::dispatch(stream_.get_executor(),
                   beast::bind_front_handler(&HttpSession::Read, shared_from_this()));
  }

 private:
  void Read() {
    parser_.emplace();
    parser_->body_limit(kMaxRequestBody);
    parser_->header_limit(16 * 1024);
    stream_.expires_after(kIdleTimeout);
    http::async_read(stream_, buffer_, *parser_,
                     beast::bind_front_handler(&HttpSession::OnRead, shared_from_this()));
  }

  void OnRead(beast::error_code ec, std::size_t) {
    if (ec == http::error::end_of_stream) return Shutdown();
    if (ec) {
      // A request the parser refused (too large, malformed): say so, then close.
      if (ec.category() == http::make_error_code(http::error::bad_target).category()) {
        Request dummy;
        dummy.version(11);
        dummy.keep_alive(false);
        Send(JsonError(dummy, http::status::bad_request, "bad request: " + ec.message()));
      }
      return;
    }
    Request req = parser_->release();
    ++server_->requests;
    const std::string from = Peer(stream_.socket());
    if (websocket::is_upgrade(req)) {
      const std::string path =
          SafeTargetPath(std::string_view(req.target().data(), req.target().size()));
      if (path != "/ws") return Send(JsonError(req, http::status::not_found, "no such socket"));
      if (!server_->Authorised(req)) {
        ++server_->refused;
        spdlog::warn("ui: a WebSocket without the token refused from {}", from);
        return Send(JsonError(req, http::status::unauthorized, "the token is missing or wrong"));
      }
      if (!server_->access_ok_host(req)) {
        ++server_->refused;
        spdlog::warn("ui: a WebSocket naming the host '{}' refused from {}",
                     std::string(req[http::field::host]), from);
        return Send(JsonError(req, http::status::forbidden, "not this machine's address"));
      }
      if (!SameOrigin(req)) {
        ++server_->refused;
        spdlog::warn("ui: a WebSocket from the page of another origin ({}) refused from {}",
                     std::string(req[http::field::origin]), from);
        return Send(JsonError(req, http::status::forbidden, "another origin's page"));
      }
      stream_.expires_never();
      auto ws = std::make_shared<WsSession>(server_, stream_.release_socket(), from);
      server_->Track(ws);
      ws->Run(std::move(req));
      return;
    }
    Send(server_->Handle(req, from));
  }

  void Send(Response res) {
    auto sp = std::make_shared<Response>(std::move(res));
    const bool close = !sp->keep_alive();
    http::async_write(stream_, *sp,
                      [self = shared_from_this(), sp, close](beast::error_code ec, std::size_t) {
                        if (ec) return;
                        if (close) return self->Shutdown();
                        self->Read();
                      });
  }

  void Shutdown() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  }

  std::shared_ptr<UiServer::Impl> server_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
};

}  // namespace

bool UiServer::Impl::access_ok_host(const Request& req) const {
  if (options.access.Required()) return true;
  beast::error_code ec;
  return LoopbackHost(req, acceptor.local_endpoint(ec).port());
}

void UiServer::Impl::Accept() {
  acceptor.async_accept(asio::make_strand(ioc),
                        [self = shared_from_this()](beast::error_code ec, tcp::socket socket) {
                          if (self->stopping) return;
                          if (!ec) {
                            auto session = std::make_shared<HttpSession>(self, std::move(socket));
                            self->Track(session);
                            session->Run();
                          }
                          self->Accept();
                        });
}

Response UiServer::Impl::Handle(const Request& req, const std::string& from) {
  const std::string path =
      SafeTargetPath(std::string_view(req.target().data(), req.target().size()));
  if (!Authorised(req)) {
    ++refused;
    spdlog::warn("ui: a request for {} without the token refused from {}",
                 path.empty() ? "?" : path, from);
    return JsonError(req, http::status::unauthorized,
                     "the token is missing or wrong: open the address binpick printed");
  }
  if (path.empty()) return JsonError(req, http::status::bad_request, "not a path served here");
  if (!access_ok_host(req)) {
    ++refused;
    spdlog::warn("ui: a request naming the host '{}' refused from {}",
                 std::string(req[http::field::host]), from);
    return JsonError(req, http::status::forbidden,
                     "not this machine's address: without a token the page is served to "
                     "http://127.0.0.1:PORT/ only");
  }

  if (req.method() == http::verb::post) {
    constexpr std::string_view kControl = "/api/control/";
    if (path.rfind(kControl, 0) != 0)
      return JsonError(req, http::status::not_found, "nothing to post to at " + path);
    if (req["X-Binpick-Control"] != "1")
      return JsonError(req, http::status::forbidden,
                       "a control needs the header X-Binpick-Control: 1");
    const std::string name = path.substr(kControl.size());
    const UiControlResult r =
        options.control ? options.control(name, from) : UiControlResult{false, "no controls"};
    return MakeResponse(
        req, r.ok ? http::status::ok : http::status::conflict,
        DumpJson(nlohmann::json{{"control", name}, {"ok", r.ok}, {"message", r.message}}) + "\n",
        "application/json");
  }
  if (req.method() != http::verb::get)
    return JsonError(req, http::status::method_not_allowed, "GET or POST only");

  if (path == "/api/snapshot")
    return MakeResponse(req, http::status::ok, hub.SnapshotJson() + "\n", "application/json");
  constexpr std::string_view kOutput = "/api/output/";
  if (path.rfind(kOutput, 0) == 0) {
    bool ok = false;
    std::string bytes = OutputFile(path.substr(kOutput.size()), &ok);
    if (!ok) return JsonError(req, http::status::not_found, "no such output of the run");
    return MakeResponse(req, http::status::ok, std::move(bytes), ContentType(path));
  }
  if (path.rfind("/api/", 0) == 0)
    return JsonError(req, http::status::not_found, "no such resource: " + path);

  const std::filesystem::path relative =
      std::filesystem::path(path == "/" ? std::string("index.html") : path.substr(1))
          .lexically_normal();
  if (relative.is_absolute() || relative.has_root_name() || relative.empty() ||
      *relative.begin() == "..")
    return JsonError(req, http::status::bad_request, "not a path served here");
  const std::filesystem::path file = options.static_root / relative;
  bool ok = false;
  std::string bytes = ReadServedFile(file, &ok);
  if (!ok) {
    if (path == "/")
      return MakeResponse(req, http::status::service_unavailable,
                          "binpick's page is not built (no " + file.string() +
                              "): run ci/setup, which builds it with npm and esbuild\n",
                          "text/plain; charset=utf-8");
    return JsonError(req, http::status::not_found, "no such file: " + path);
  }
  Response res = MakeResponse(req, http::status::ok, std::move(bytes), ContentType(file));
  if (path == "/" && options.access.Required()) {
    // The page's own later requests (pictures) carry the token as a cookie of this server only.
    res.set(http::field::set_cookie,
            "binpick_token=" + options.access.token + "; Path=/; HttpOnly; SameSite=Strict");
  }
  return res;
}

UiServer::UiServer(UiHub& hub, UiServerOptions options)
    : impl_(std::make_shared<Impl>(hub, std::move(options))) {
  impl_->Listen();
  impl_->Accept();
  impl_->thread = std::thread([impl = impl_] {
    for (;;) {
      try {
        impl->ioc.run();
        return;
      } catch (const std::exception& e) {
        spdlog::error("ui: the server's thread: {}", e.what());  // and on serving
      }
    }
  });
}

UiServer::~UiServer() {
  impl_->stopping = true;
  // Every connection ended on the server's thread; its run() then returns for want of work. A
  // connection that does not end within 2 s is left to the process's exit.
  asio::post(impl_->ioc, [impl = impl_] { impl->AbortAll(); });
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (!impl_->ioc.stopped() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  impl_->ioc.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
  // No client of this server stays in the hub: its wake-up would post to an executor that goes
  // with the server.
  for (const UiHub::ClientId id : impl_->clients) impl_->hub.Leave(id);
  impl_->clients.clear();
}

std::uint16_t UiServer::Port() const {
  beast::error_code ec;
  return impl_->acceptor.local_endpoint(ec).port();
}

std::string UiServer::Url() const {
  std::string url =
      "http://" + impl_->options.endpoint.address + ":" + std::to_string(Port()) + "/";
  if (impl_->options.access.Required()) url += "?token=" + impl_->options.access.token;
  return url;
}

void UiServer::ServeOutputs(const std::filesystem::path& folder, std::vector<std::string> names) {
  std::lock_guard lock(impl_->outputs_mutex);
  impl_->outputs_folder = folder;
  impl_->outputs.clear();
  for (std::string& n : names)
    if (!n.empty() && n.find('/') == std::string::npos && n.find("..") == std::string::npos)
      impl_->outputs.insert(std::move(n));
}

UiServer::Counters UiServer::GetCounters() const {
  return {impl_->requests.load(), impl_->refused.load(), impl_->websockets.load()};
}

std::filesystem::path DefaultUiRoot() {
  if (const char* dir = std::getenv("BINPICK_UI_DIR"); dir && *dir) return dir;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "ui";
  return exe.parent_path() / "ui";
}

}  // namespace binpick::control::internal

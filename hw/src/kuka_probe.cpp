#include <cerrno>
#include <cstring>
#include <functional>
#include <string>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <binpick/hw/kuka_probe.hpp>

namespace binpick::hw {

namespace {

class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

int MillisecondsLeft(std::chrono::steady_clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
      deadline - std::chrono::steady_clock::now());
  return left.count() > 0 ? static_cast<int>(left.count()) : 0;
}

// poll() for one descriptor until the deadline, resumed when a signal interrupts it; true when
// it is readable.
bool Readable(int fd, std::chrono::steady_clock::time_point deadline) {
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    const int n = ::poll(&p, 1, MillisecondsLeft(deadline));
    if (n > 0) return true;
    if (n == 0 || errno != EINTR) return false;
  }
}

std::string Seconds(std::chrono::milliseconds ms) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f s", std::chrono::duration<double>(ms).count());
  return text;
}

}  // namespace

KukaLinkProbe ProbeKukaLink(const KukaLinkConfig& link, std::chrono::milliseconds wait,
                            const std::function<void(int)>& on_listening) {
  KukaLinkProbe r;
  std::string where = link.listen_address + ":" + std::to_string(link.port);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(link.port));
  if (::inet_pton(AF_INET, link.listen_address.c_str(), &addr.sin_addr) != 1) {
    r.detail = "robot.kuka.listen_address '" + link.listen_address + "' is not an IPv4 address";
    return r;
  }
  Fd server(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (server.get() < 0) {
    r.detail = std::string("cannot open a socket: ") + std::strerror(errno);
    return r;
  }
  const int one = 1;
  ::setsockopt(server.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(server.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr) ||
      ::listen(server.get(), 4)) {
    r.detail = "cannot listen on " + where + ": " + std::strerror(errno) +
               (errno == EADDRNOTAVAIL ? " (the address is not one of this PC's)"
                : errno == EADDRINUSE  ? " (another program holds the port)"
                                       : "");
    return r;
  }
  socklen_t len = sizeof addr;
  ::getsockname(server.get(), reinterpret_cast<sockaddr*>(&addr), &len);
  r.port = ntohs(addr.sin_port);
  where = link.listen_address + ":" + std::to_string(r.port);
  r.listening = true;
  if (on_listening) on_listening(r.port);

  const auto deadline = std::chrono::steady_clock::now() + wait;
  while (!r.connected) {
    if (!Readable(server.get(), deadline)) {
      r.detail = "no controller connected to " + where + " within " + Seconds(wait) +
                 " (expected from " + link.controller_address +
                 "): is the KRL program running and RSI's configuration pointing at this PC?";
      for (std::size_t i = 0; i < r.refused.size(); ++i)
        r.detail += (i ? ", " : " Refused: ") + r.refused[i];
      return r;
    }
    sockaddr_in peer{};
    socklen_t peer_len = sizeof peer;
    Fd client(::accept4(server.get(), reinterpret_cast<sockaddr*>(&peer), &peer_len, SOCK_CLOEXEC));
    if (client.get() < 0) continue;
    char text[INET_ADDRSTRLEN] = {};
    ::inet_ntop(AF_INET, &peer.sin_addr, text, sizeof text);
    if (link.controller_address != text) {
      r.refused.emplace_back(text);
      continue;  // closed by Fd
    }
    r.connected = true;
    // Read until a whole non-empty <Rob> document has come.
    std::string data;
    char chunk[4096];
    for (;;) {
      if (!Readable(client.get(), deadline)) {
        r.detail = "the controller at " + std::string(text) + " connected but sent no whole " +
                   "<Rob> document within " + Seconds(wait) + " (" + std::to_string(data.size()) +
                   " bytes came)";
        return r;
      }
      const ssize_t n = ::recv(client.get(), chunk, sizeof chunk, 0);
      if (n <= 0) {
        r.detail = "the controller at " + std::string(text) + " closed the connection after " +
                   std::to_string(data.size()) + " bytes, before a whole <Rob> document";
        return r;
      }
      data.append(chunk, static_cast<std::size_t>(n));
      for (std::size_t end; (end = data.find("</Rob>")) != std::string::npos;) {
        const std::string doc = data.substr(0, end + 6);
        data.erase(0, end + 6);
        const std::size_t ipoc = doc.find("<IPOC>");
        if (ipoc == std::string::npos) continue;  // the empty first frame
        r.ipoc = std::strtoull(doc.c_str() + ipoc + 6, nullptr, 10);
        r.framed = true;
        r.detail = "the controller at " + std::string(text) + " sent <Rob> with IPOC " +
                   std::to_string(r.ipoc);
        return r;
      }
      if (data.size() > 65536) {
        r.detail = "the controller at " + std::string(text) + " sent 64 KiB without a </Rob>";
        return r;
      }
    }
  }
  return r;
}

}  // namespace binpick::hw

#include "ui_hub.hpp"

#include <algorithm>
#include <cstdio>
#include <random>
#include <utility>

#include <arpa/inet.h>
#include <nlohmann/json.hpp>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/numbers.hpp>

namespace binpick::control::internal {

std::string DumpJson(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

UiFrame MakeUiFrame(const std::string& topic, std::string payload, bool binary) {
  UiFrame f;
  f.topic = topic;
  f.binary = binary;
  f.payload = std::make_shared<const std::string>(std::move(payload));
  f.data = binary ? f.payload
                  : std::make_shared<const std::string>("{\"topic\":\"" + topic +
                                                        "\",\"data\":" + *f.payload + "}");
  return f;
}

void UiHub::Enqueue(Client& c, const UiFrame& f) {
  for (UiFrame& queued : c.queue) {
    if (queued.topic == f.topic) {
      queued = f;  // the older is superseded; the topic keeps its place in the queue
      ++stats_.superseded;
      return;
    }
  }
  c.queue.push_back(f);
}

void UiHub::Publish(const std::string& topic, std::string data, bool binary) {
  UiFrame f = MakeUiFrame(topic, std::move(data), binary);
  std::vector<std::function<void()>> wakes;
  {
    std::lock_guard lock(mutex_);
    ++stats_.published;
    if (latest_.find(topic) == latest_.end()) order_.push_back(topic);
    latest_[topic] = f;
    for (auto& [id, c] : clients_) {
      Enqueue(c, f);
      wakes.push_back(c.wake);
    }
  }
  for (const auto& wake : wakes)
    if (wake) wake();
}

void UiHub::SendTo(ClientId client, const std::string& topic, std::string data) {
  std::function<void()> wake;
  {
    std::lock_guard lock(mutex_);
    const auto it = clients_.find(client);
    if (it == clients_.end()) return;
    Enqueue(it->second, MakeUiFrame(topic, std::move(data), false));
    wake = it->second.wake;
  }
  if (wake) wake();
}

UiHub::ClientId UiHub::Join(std::function<void()> wake) {
  ClientId id = 0;
  {
    std::lock_guard lock(mutex_);
    id = next_id_++;
    Client& c = clients_[id];
    c.wake = wake;
    for (const std::string& topic : order_) c.queue.push_back(latest_.at(topic));
    stats_.clients = clients_.size();
  }
  if (wake) wake();
  return id;
}

void UiHub::Leave(ClientId client) {
  std::lock_guard lock(mutex_);
  clients_.erase(client);
  stats_.clients = clients_.size();
}

bool UiHub::Take(ClientId client, UiFrame* frame) {
  std::lock_guard lock(mutex_);
  const auto it = clients_.find(client);
  if (it == clients_.end() || it->second.queue.empty()) return false;
  *frame = std::move(it->second.queue.front());
  it->second.queue.erase(it->second.queue.begin());
  it->second.sending = true;
  ++stats_.delivered;
  return true;
}

void UiHub::Sent(ClientId client) {
  std::lock_guard lock(mutex_);
  if (const auto it = clients_.find(client); it != clients_.end()) it->second.sending = false;
}

std::string UiHub::SnapshotJson() const {
  std::lock_guard lock(mutex_);
  std::string out = "{";
  bool first = true;
  for (const std::string& topic : order_) {
    const UiFrame& f = latest_.at(topic);
    if (f.binary) continue;
    if (!first) out += ",";
    first = false;
    out += "\"" + topic + "\":" + *f.payload;  // topics are the server's own names
  }
  return out + "}";
}

std::string UiHub::Latest(const std::string& topic) const {
  std::lock_guard lock(mutex_);
  const auto it = latest_.find(topic);
  return it == latest_.end() ? std::string() : *it->second.payload;
}

bool UiHub::Drained() const {
  std::lock_guard lock(mutex_);
  for (const auto& [id, c] : clients_)
    if (!c.queue.empty() || c.sending) return false;
  return true;
}

UiHub::Stats UiHub::GetStats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

// ---- Access ------------------------------------------------------------------------------------

std::string NewUiToken() {
  std::random_device random;
  std::string token;
  char hex[9];
  for (int i = 0; i < 4; ++i) {
    std::snprintf(hex, sizeof hex, "%08x", static_cast<unsigned>(random()));
    token += hex;
  }
  return token;
}

UiAccess MakeUiAccess(std::string_view address, std::string_view given) {
  UiAccess access;
  if (!given.empty()) {
    if (given.size() < 16)
      throw Error("--ui-token: " + std::to_string(given.size()) +
                  " characters; a token needs at least 16");
    for (const char ch : given) {
      if (ch <= ' ' || ch > '~')
        throw Error("--ui-token: only printable ASCII without spaces (it goes into a URL)");
      if (ch == '&' || ch == '#' || ch == '%' || ch == ';' || ch == '"' || ch == '\\')
        throw Error(std::string("--ui-token: the character '") + ch +
                    "' would have to be escaped in a URL or a cookie; use letters and digits");
    }
    access.token = std::string(given);
    return access;
  }
  if (address != "127.0.0.1") {
    access.token = NewUiToken();
    access.generated = true;
  }
  return access;
}

bool SameToken(std::string_view expected, std::string_view offered) {
  // Every character of the longer is looked at, whatever matched before.
  unsigned diff = expected.size() == offered.size() ? 0u : 1u;
  const std::size_t n = std::max(expected.size(), offered.size());
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char a = i < expected.size() ? static_cast<unsigned char>(expected[i]) : 0;
    const unsigned char b = i < offered.size() ? static_cast<unsigned char>(offered[i]) : 0;
    diff |= static_cast<unsigned>(a ^ b);
  }
  return diff == 0 && !expected.empty();
}

namespace {

// The value of `key` in "k1=v1<sep>k2=v2..." (spaces after a separator skipped), "" if absent.
std::string ValueOf(std::string_view list, std::string_view key, char sep) {
  std::size_t pos = 0;
  while (pos <= list.size()) {
    std::size_t end = list.find(sep, pos);
    if (end == std::string_view::npos) end = list.size();
    std::string_view item = list.substr(pos, end - pos);
    while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
    if (item.size() > key.size() && item.substr(0, key.size()) == key && item[key.size()] == '=')
      return std::string(item.substr(key.size() + 1));
    pos = end + 1;
  }
  return "";
}

}  // namespace

std::string OfferedToken(std::string_view target, std::string_view authorization,
                         std::string_view cookie) {
  constexpr std::string_view kBearer = "Bearer ";
  if (authorization.size() > kBearer.size() && authorization.substr(0, kBearer.size()) == kBearer)
    return std::string(authorization.substr(kBearer.size()));
  if (const std::size_t q = target.find('?'); q != std::string_view::npos) {
    std::string_view query = target.substr(q + 1);
    if (const std::size_t hash = query.find('#'); hash != std::string_view::npos)
      query = query.substr(0, hash);
    if (std::string t = ValueOf(query, "token", '&'); !t.empty()) return t;
  }
  return ValueOf(cookie, "binpick_token", ';');
}

UiEndpoint ParseUiEndpoint(std::string_view text) {
  UiEndpoint e;
  std::string_view port = text;
  if (const std::size_t colon = text.rfind(':'); colon != std::string_view::npos) {
    e.address = std::string(text.substr(0, colon));
    port = text.substr(colon + 1);
    in_addr parsed{};
    if (inet_pton(AF_INET, e.address.c_str(), &parsed) != 1)
      throw Error("--ui " + std::string(text) + ": '" + e.address +
                  "' is not an IPv4 address (the page is served on one address: 127.0.0.1, "
                  "or the cell PC's own)");
  }
  const Result<std::uint64_t> p = ParseUnsigned(port, 65535);
  if (!p)
    throw Error("--ui " + std::string(text) + ": the port '" + std::string(port) + "': " +
                p.Error() + " (expected [ADDRESS:]PORT, PORT 0 to 65535; 0 picks a free one)");
  e.port = static_cast<std::uint16_t>(*p);
  return e;
}

std::string SafeTargetPath(std::string_view target) {
  std::string_view path = target.substr(0, target.find_first_of("?#"));
  if (path.empty() || path.front() != '/') return "";
  if (path.find("..") != std::string_view::npos) return "";
  // An empty segment ("//etc/passwd") would make the rest an absolute path of its own.
  if (path.find("//") != std::string_view::npos) return "";
  for (const char ch : path)
    if (ch == '\\' || ch == '\0' || ch == '%' || static_cast<unsigned char>(ch) < 0x20) return "";
  return std::string(path);
}

}  // namespace binpick::control::internal

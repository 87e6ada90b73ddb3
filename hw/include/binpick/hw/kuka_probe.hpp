// A check of the KUKA RSI link that moves nothing: does the configured controller connect to the
// PC's server and send a <Rob> document? For `binpick clear --dry-run`; the driver proper is
// KukaRobot (PROTOCOL.md).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <binpick/hw/cell_config.hpp>

namespace binpick::hw {

struct KukaLinkProbe {
  bool listening = false;  // the server socket was bound and listens
  bool connected = false;  // the configured controller connected
  bool framed = false;     // ... and sent a whole <Rob> document
  std::uint64_t ipoc = 0;  // that document's IPOC
  int port = 0;            // the port listened on (the configured one, or the one picked for 0)
  std::vector<std::string> refused;  // peers that connected from another address
  std::string detail;                // what went wrong, or what was seen
};

/// Listens on kuka.listen_address:kuka.port for up to `wait`, accepts only
/// kuka.controller_address, reads its first <Rob> document (the first frame may be empty and is
/// skipped; a document may come in pieces) and closes without answering, so the controller's RSI
/// stops and the robot holds still. Never throws for network trouble: it is all in the result.
/// `on_listening` is called once the socket listens (tests start their fake controller there).
KukaLinkProbe ProbeKukaLink(const KukaLinkConfig& link, std::chrono::milliseconds wait,
                            const std::function<void(int port)>& on_listening = {});

}  // namespace binpick::hw

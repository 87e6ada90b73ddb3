// The dry-run check of the KUKA link against fake controllers on loopback.
#include <string>
#include <thread>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <binpick/hw/kuka_probe.hpp>

namespace binpick::hw {
namespace {

// Connects from `from` to 127.0.0.1:port and sends the pieces, then closes.
void Controller(const std::string& from, int port, std::vector<std::string> pieces) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in local{};
  local.sin_family = AF_INET;
  ::inet_pton(AF_INET, from.c_str(), &local.sin_addr);
  ::bind(fd, reinterpret_cast<sockaddr*>(&local), sizeof local);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  ::inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0) {
    for (const std::string& p : pieces) {
      ::send(fd, p.data(), p.size(), MSG_NOSIGNAL);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  ::close(fd);
}

KukaLinkConfig Link() {
  KukaLinkConfig link;
  link.listen_address = "127.0.0.1";
  link.port = 0;  // any free port
  link.controller_address = "127.0.0.1";
  return link;
}

const std::string kRob =
    "<Rob Type=\"KUKA\"><RIst X=\"812.31\" Y=\"-20.05\" Z=\"402.10\" A=\"180.00\" B=\"0.00\" "
    "C=\"180.00\"/><Stat Flag=\"0\" Vac=\"0\"/><Delay D=\"0\"/><IPOC>4208151</IPOC></Rob>\r\n";

TEST(KukaLinkProbe, AControllerThatSendsAnEmptyFrameThenADocumentInPiecesIsFramed) {
  std::thread controller;
  const KukaLinkProbe r = ProbeKukaLink(Link(), std::chrono::milliseconds(3000), [&](int port) {
    controller = std::thread(
        Controller, "127.0.0.1", port,
        std::vector<std::string>{"<Rob Type=\"KUKA\"></Rob>", kRob.substr(0, 50), kRob.substr(50)});
  });
  controller.join();
  EXPECT_TRUE(r.listening);
  EXPECT_TRUE(r.connected);
  EXPECT_TRUE(r.framed) << r.detail;
  EXPECT_EQ(r.ipoc, 4208151u);
  EXPECT_EQ(r.detail, "the controller at 127.0.0.1 sent <Rob> with IPOC 4208151");
}

TEST(KukaLinkProbe, NoControllerIsReportedAfterTheWait) {
  const auto t0 = std::chrono::steady_clock::now();
  const KukaLinkProbe r = ProbeKukaLink(Link(), std::chrono::milliseconds(200));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  EXPECT_TRUE(r.listening);
  EXPECT_FALSE(r.connected);
  EXPECT_NE(r.detail.find("no controller connected to 127.0.0.1:" + std::to_string(r.port) +
                          " within 0.2 s (expected from 127.0.0.1)"),
            std::string::npos)
      << r.detail;
}

TEST(KukaLinkProbe, APeerFromAnotherAddressIsRefusedAndTheControllerStillAccepted) {
  std::thread intruder, controller;
  const KukaLinkProbe r = ProbeKukaLink(Link(), std::chrono::milliseconds(3000), [&](int port) {
    intruder = std::thread(Controller, "127.0.0.2", port, std::vector<std::string>{kRob});
    controller = std::thread([port] {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      Controller("127.0.0.1", port, {kRob});
    });
  });
  intruder.join();
  controller.join();
  ASSERT_EQ(r.refused.size(), 1u);
  EXPECT_EQ(r.refused[0], "127.0.0.2");
  EXPECT_TRUE(r.framed) << r.detail;
}

TEST(KukaLinkProbe, AControllerThatVanishesMidFrameIsReported) {
  std::thread controller;
  const KukaLinkProbe r = ProbeKukaLink(Link(), std::chrono::milliseconds(3000), [&](int port) {
    controller =
        std::thread(Controller, "127.0.0.1", port, std::vector<std::string>{kRob.substr(0, 40)});
  });
  controller.join();
  EXPECT_TRUE(r.connected);
  EXPECT_FALSE(r.framed);
  EXPECT_EQ(r.detail,
            "the controller at 127.0.0.1 closed the connection after 40 bytes, before a whole "
            "<Rob> document");
}

TEST(KukaLinkProbe, APortInUseOrAForeignAddressIsReported) {
  KukaLinkConfig first = Link();
  int port = 0;
  std::string second_detail;
  ProbeKukaLink(first, std::chrono::milliseconds(300), [&](int p) {
    port = p;
    KukaLinkConfig second = Link();
    second.port = p;
    second_detail = ProbeKukaLink(second, std::chrono::milliseconds(10)).detail;
  });
  EXPECT_NE(second_detail.find("another program holds the port"), std::string::npos)
      << second_detail;
  KukaLinkConfig foreign = Link();
  foreign.listen_address = "192.0.2.1";  // TEST-NET-1: never this machine's
  const KukaLinkProbe r = ProbeKukaLink(foreign, std::chrono::milliseconds(10));
  EXPECT_FALSE(r.listening);
  EXPECT_NE(r.detail.find("the address is not one of this PC's"), std::string::npos) << r.detail;
}

}  // namespace
}  // namespace binpick::hw

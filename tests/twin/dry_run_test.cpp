// binpick clear --dry-run's robot check against a fake KUKA controller on loopback.
#include <sstream>

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>

#include "commands.hpp"
#include "hw/fake_controller.hpp"

namespace binpick::control::internal {
namespace {

int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

// The twin's cell with the KUKA driver listening on loopback for a controller from 127.0.0.1.
hw::CellConfig KukaOnLoopback() {
  hw::CellConfig cfg = hw::LoadCellConfig(BINPICK_SCENES_DIR "/cell.yaml");
  cfg.robot.backend = hw::RobotBackend::kKuka;
  cfg.robot.kuka.listen_address = "127.0.0.1";
  cfg.robot.kuka.controller_address = "127.0.0.1";
  cfg.robot.kuka.port = FreePort();
  return cfg;
}

TEST(DryRun, AConnectedControllerIsReportedWithItsPoseAndStatus) {
  const hw::CellConfig cfg = KukaOnLoopback();
  hw::test::FakeController controller;
  controller.connect_attempts = 150;  // 3 s: the dry run starts listening after it
  controller.Start(cfg.robot.kuka.port);
  std::ostringstream out, err;
  CliContext ctx{out, err};
  const int code = DryRun(ctx, cfg, std::chrono::milliseconds(3000));
  controller.Join();
  const std::string text = out.str();
  EXPECT_NE(text.find("robot    kuka         ok       the controller at 127.0.0.1 is connected: "
                      "TCP X 750.00 Y 70.00 Z 440.00 A 180.00 B 0.00 C 180.00, status 0, vacuum "
                      "off"),
            std::string::npos)
      << text;
  // The camera and scanner are the twin's; the calibration is the twin's nominal one.
  EXPECT_NE(text.find("calib                 MISSING"), std::string::npos) << text;
  EXPECT_EQ(code, kExitUnreachable);
}

// A controller that connects and sends only garbage is not "no controller connected".
TEST(DryRun, AControllerThatConnectsButSendsGarbageIsNamedAsSuch) {
  const hw::CellConfig cfg = KukaOnLoopback();
  hw::test::FakeController controller;
  controller.only_garbage = true;
  controller.connect_attempts = 150;
  controller.Start(cfg.robot.kuka.port);
  std::ostringstream out, err;
  CliContext ctx{out, err};
  const int code = DryRun(ctx, cfg, std::chrono::milliseconds(1500));
  controller.Join();
  const std::string text = out.str();
  EXPECT_EQ(text.find("no controller connected"), std::string::npos) << text;
  EXPECT_NE(text.find("the controller at 127.0.0.1 connected"), std::string::npos) << text;
  EXPECT_NE(text.find("did not parse"), std::string::npos) << text;
  EXPECT_EQ(code, kExitUnreachable);
}

}  // namespace
}  // namespace binpick::control::internal

// The KUKA driver against a fake controller on loopback that speaks RSI's real documents every
// 12 ms and plays the KRL program's side of the handshake, with each fault of the issue on demand.
#include <atomic>
#include <chrono>
#include <mutex>
#include <string>
#include <thread>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <binpick/hw/kuka_robot.hpp>
#include <binpick/hw/rsi.hpp>

namespace binpick::hw {
namespace {

using namespace std::chrono_literals;

class FakeController {
 public:
  // What the fake does wrong, once or from some point on.
  std::atomic<bool> garbage_once{false};    // a document that does not parse
  std::atomic<bool> split_once{false};      // a document in two writes
  std::atomic<bool> double_once{false};     // two documents in one write
  std::atomic<bool> ipoc_back_once{false};  // an IPOC below the last
  std::atomic<bool> silent{false};          // stops sending, keeps the connection
  std::atomic<bool> vanish_on_ack{false};   // closes the connection once it acknowledged
  std::atomic<bool> never_ack{false};       // ignores commands
  std::atomic<int> wrong_status_on_ack{0};  // reports this instead of the acknowledgement
  std::atomic<bool> vacuum_lost_on_ack{false};
  std::atomic<int> cycles_per_command{5};

  std::atomic<int> sen_received{0};
  std::atomic<int> ipoc_mismatches{0};
  std::atomic<int> max_command_seen{0};

  void Start(int port, const std::string& from = "127.0.0.1") {
    thread_ = std::thread([this, port, from] { Run(port, from); });
  }
  void Join() {
    done_ = true;
    if (thread_.joinable()) thread_.join();
  }
  ~FakeController() { Join(); }
  int Status() const { return status_.load(); }

 private:
  void Run(int port, const std::string& from) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in local{};
    local.sin_family = AF_INET;
    ::inet_pton(AF_INET, from.c_str(), &local.sin_addr);
    ::bind(fd, reinterpret_cast<sockaddr*>(&local), sizeof local);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(port));
    ::inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      ::close(fd);
      return;
    }
    timeval tv{0, 11000};  // the answer must come within the cycle
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    const std::string empty = "<Rob Type=\"KUKA\"></Rob>\r\n";
    ::send(fd, empty.data(), empty.size(), MSG_NOSIGNAL);
    rsi::Framer framer("</Sen>");
    rsi::RobFrame rob;
    rob.pose = {750, 70, 440, 180, 0, 180};
    rob.axes_deg = {0, -90, 90, 0, 90, 0};
    rob.has_axes = true;
    std::uint64_t ipoc = 1000;
    int countdown = 0;
    int command = 0;
    auto next = std::chrono::steady_clock::now();
    while (!done_) {
      next += 12ms;
      std::this_thread::sleep_until(next);
      if (silent) continue;
      rob.ipoc = ++ipoc;
      if (ipoc_back_once.exchange(false)) rob.ipoc = ipoc - 5;
      rob.status = status_;
      char text[1024];
      const std::size_t n = rsi::FormatRob(rob, text);
      std::string out(text, n);
      if (garbage_once.exchange(false)) out = "<Rob><RIst X=\"oops\"/></Rob>\r\n" + out;
      if (double_once.exchange(false)) {
        rsi::RobFrame older = rob;
        older.ipoc = rob.ipoc - 1;
        char t2[1024];
        out = std::string(t2, rsi::FormatRob(older, t2)) + out;
      }
      if (split_once.exchange(false)) {
        ::send(fd, out.data(), 30, MSG_NOSIGNAL);
        std::this_thread::sleep_for(2ms);
        ::send(fd, out.data() + 30, out.size() - 30, MSG_NOSIGNAL);
      } else {
        ::send(fd, out.data(), out.size(), MSG_NOSIGNAL);
      }
      char in[2048];
      const ssize_t got = ::recv(fd, in, sizeof in, 0);
      if (got <= 0) continue;  // late: the controller just counts it
      framer.Append({in, static_cast<std::size_t>(got)});
      while (auto doc = framer.Next()) {
        rsi::SenFrame sen;
        if (rsi::ParseSen(*doc, &sen) != rsi::ParseStatus::kOk) continue;
        ++sen_received;
        if (sen.ipoc != rob.ipoc) ++ipoc_mismatches;
        max_command_seen = std::max(max_command_seen.load(), sen.command);
        // The KRL program's side of the handshake.
        const int st = status_;
        if (sen.command == 0) {
          if (st > 0) status_ = st % 2 == 0 ? 0 : kuka::kStatusFault;  // 0 mid-command: hold
          if (st > 0) command = 0;
        } else if (command == 0 && !never_ack && (st == 0 || (st < 0 && sen.command == 13))) {
          command = sen.command;
          if (wrong_status_on_ack) {
            status_ = wrong_status_on_ack.load();
            command = 0;
          } else if (vacuum_lost_on_ack) {
            status_ = kuka::kStatusVacuumLost;
            command = 0;
          } else {
            status_ = command;
            countdown = cycles_per_command;
          }
          if (vanish_on_ack) {
            ::close(fd);
            return;
          }
        }
        if (command != 0 && status_ == command && --countdown <= 0) {
          status_ = command + 1;
          for (int i = 0; i < 6; ++i) rob.pose[i] = sen.pose[i];
        }
      }
    }
    ::close(fd);
  }

  std::thread thread_;
  std::atomic<bool> done_{false};
  std::atomic<int> status_{0};
};

CellConfig Config() {
  CellConfig c;
  c.robot.backend = RobotBackend::kKuka;
  c.robot.kuka.listen_address = "127.0.0.1";
  c.robot.kuka.port = 0;
  c.robot.kuka.controller_address = "127.0.0.1";
  c.calibration.X_FlangeTcp = FromKuka({0, 0, 180, 90, 0, 0});
  c.safety.workspace_min = {0.25, -0.7, 0.06};
  c.safety.workspace_max = {1.3, 0.7, 1.4};
  return c;
}

struct KukaRobotTest : ::testing::Test {
  KukaRobot robot{"robot", Config(), std::make_shared<SteadyClock>()};
  FakeController controller;

  void SetUp() override {
    robot.Configure();
    robot.Activate();
  }
  void Connect(const std::string& from = "127.0.0.1") {
    controller.Start(robot.Port(), from);
    for (int i = 0; i < 200 && !robot.Connected(); ++i) std::this_thread::sleep_for(5ms);
    ASSERT_TRUE(robot.Connected());
  }
  void TearDown() override { controller.Join(); }
};

const Pose kTarget = FromKuka({760, 60, 400, 180, 0, 180});

TEST_F(KukaRobotTest, ACommandRunsTheWholeHandshakeAndEveryAnswerEchoesItsIpoc) {
  Connect();
  const CommandResult r = robot.Execute(CameraPoseCommand{kTarget}, 5s);
  ASSERT_EQ(r.status, CommandStatus::kDone) << r.detail;
  EXPECT_GT(r.acknowledged.count(), 0);
  EXPECT_GT(r.done, r.acknowledged);  // five cycles in between
  EXPECT_GE(r.done - r.acknowledged, 40ms);
  EXPECT_EQ(r.state.status, 0);
  EXPECT_LT((robot.LatestState().X_BaseTcp.translation() - kTarget.translation()).norm(), 1e-6);
  EXPECT_EQ(controller.ipoc_mismatches.load(), 0);
  EXPECT_EQ(controller.max_command_seen.load(), 3);
  const KukaLinkStats s = robot.LinkStats();
  EXPECT_EQ(s.connections, 1u);
  EXPECT_EQ(s.empty_frames, 1u);
  EXPECT_EQ(s.malformed, 0u);
  EXPECT_GE(s.frames, 7u);  // five cycles of motion and the handshake's own
  EXPECT_EQ(s.answered, s.frames);
  // Poses were published every cycle on the cell clock.
  const PoseHistory h = robot.PosesBetween(r.acknowledged, r.done);
  EXPECT_GE(h.Size(), 4u);
}

TEST_F(KukaRobotTest, ATargetOutsideTheEnvelopeIsRefusedBeforeAnythingIsSent) {
  Connect();
  const CommandResult r =
      robot.Execute(CameraPoseCommand{FromKuka({760, 60, 20, 180, 0, 180})}, 2s);
  EXPECT_EQ(r.status, CommandStatus::kRefused);
  EXPECT_NE(r.detail.find("outside the safety envelope"), std::string::npos) << r.detail;
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(controller.max_command_seen.load(), 0);
  const CommandResult far =
      robot.Execute(CameraPoseCommand{FromKuka({1290, 0, 1390, 0, 90, 0})}, 2s);
  EXPECT_EQ(far.status, CommandStatus::kRefused) << far.detail;
}

TEST_F(KukaRobotTest, MalformedSplitDoubleAndBackwardDocumentsAreCountedAndTheLinkGoesOn) {
  Connect();
  controller.garbage_once = true;
  std::this_thread::sleep_for(40ms);
  controller.split_once = true;
  std::this_thread::sleep_for(40ms);
  controller.double_once = true;
  std::this_thread::sleep_for(40ms);
  controller.ipoc_back_once = true;
  std::this_thread::sleep_for(40ms);
  const KukaLinkStats s = robot.LinkStats();
  EXPECT_EQ(s.malformed, 1u);
  EXPECT_GE(s.skipped, 1u);
  EXPECT_GE(s.ipoc_backwards, 1u);
  const CommandResult r = robot.Execute(CameraPoseCommand{kTarget}, 5s);
  EXPECT_EQ(r.status, CommandStatus::kDone) << r.detail;
  EXPECT_EQ(controller.ipoc_mismatches.load(), 0);
}

TEST_F(KukaRobotTest, AControllerThatVanishesMidCommandEndsItAsDisconnectedAndMayComeBack) {
  Connect();
  controller.vanish_on_ack = true;
  const CommandResult r = robot.Execute(CameraPoseCommand{kTarget}, 5s);
  EXPECT_EQ(r.status, CommandStatus::kDisconnected) << r.detail;
  controller.Join();
  for (int i = 0; i < 100 && robot.Connected(); ++i) std::this_thread::sleep_for(5ms);
  EXPECT_FALSE(robot.Connected());
  FakeController again;
  again.Start(robot.Port());
  for (int i = 0; i < 200 && !robot.Connected(); ++i) std::this_thread::sleep_for(5ms);
  ASSERT_TRUE(robot.Connected());
  EXPECT_EQ(robot.Execute(CameraPoseCommand{kTarget}, 5s).status, CommandStatus::kDone);
  EXPECT_EQ(robot.LinkStats().connections, 2u);
  again.Join();
}

TEST_F(KukaRobotTest, ASilentControllerIsDisconnectedAfterTenCycles) {
  Connect();
  controller.never_ack = true;
  std::thread quiet([&] {
    std::this_thread::sleep_for(60ms);
    controller.silent = true;
  });
  const auto t0 = std::chrono::steady_clock::now();
  const CommandResult r = robot.Execute(CameraPoseCommand{kTarget}, 5s);
  quiet.join();
  EXPECT_EQ(r.status, CommandStatus::kDisconnected) << r.detail;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
  for (int i = 0; i < 100 && robot.LinkStats().silences == 0; ++i) std::this_thread::sleep_for(5ms);
  EXPECT_EQ(robot.LinkStats().silences, 1u);
}

TEST_F(KukaRobotTest, AnUnexpectedStatusIsAFault) {
  Connect();
  controller.wrong_status_on_ack = 5;  // a scan's acknowledgement for a camera pose
  const CommandResult r = robot.Execute(CameraPoseCommand{kTarget}, 5s);
  EXPECT_EQ(r.status, CommandStatus::kFault);
  EXPECT_NE(r.detail.find("status 5"), std::string::npos) << r.detail;
}

TEST_F(KukaRobotTest, AVacuumLostFaultIsReportedAndAcknowledged) {
  Connect();
  controller.vacuum_lost_on_ack = true;
  const CommandResult r =
      robot.Execute(DropCommand{FromKuka({500, 400, 170, 180, 0, 180}), 0.05}, 5s);
  EXPECT_EQ(r.status, CommandStatus::kFault);
  EXPECT_TRUE(r.vacuum_lost);
  EXPECT_TRUE(robot.LatestState().fault);
  controller.vacuum_lost_on_ack = false;
  std::string why;
  EXPECT_TRUE(robot.AcknowledgeFault(&why)) << why;
  EXPECT_EQ(robot.LatestState().status, 0);
  EXPECT_FALSE(robot.LatestState().fault);
}

TEST_F(KukaRobotTest, NoAnswerInTimeIsATimeoutAndTheRobotIsToldToStop) {
  Connect();
  controller.never_ack = true;
  const CommandResult r = robot.Execute(CameraPoseCommand{kTarget}, 200ms);
  EXPECT_EQ(r.status, CommandStatus::kTimeout) << r.detail;
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(controller.Status(), 0);
}

TEST_F(KukaRobotTest, StopEndsARunningCommand) {
  Connect();
  controller.cycles_per_command = 1000;
  std::thread stopper([&] {
    std::this_thread::sleep_for(100ms);
    robot.Stop();
  });
  const CommandResult r = robot.Execute(CameraPoseCommand{kTarget}, 10s);
  stopper.join();
  EXPECT_EQ(r.status, CommandStatus::kStopped) << r.detail;
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(controller.Status(), kuka::kStatusFault);  // 0 mid-command: the program holds
}

TEST_F(KukaRobotTest, APeerFromAnotherAddressIsRefused) {
  FakeController intruder;
  intruder.Start(robot.Port(), "127.0.0.2");
  for (int i = 0; i < 100 && robot.LinkStats().refused_peers == 0; ++i)
    std::this_thread::sleep_for(5ms);
  EXPECT_EQ(robot.LinkStats().refused_peers, 1u);
  EXPECT_FALSE(robot.Connected());
  intruder.Join();
  const CommandResult r = robot.Execute(CameraPoseCommand{kTarget}, 1s);
  EXPECT_EQ(r.status, CommandStatus::kDisconnected);
  EXPECT_NE(r.detail.find("not connected"), std::string::npos) << r.detail;
}

}  // namespace
}  // namespace binpick::hw

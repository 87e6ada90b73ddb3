// The real robot: hw::Robot over KUKA RSI's Ethernet XML channel (PROTOCOL.md). The PC is the
// TCP server; the KRC connects and sends a <Rob> every 12 ms; the cycle thread answers each with a
// <Sen> that echoes its IPOC and carries the command of the handshake.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/robot.hpp>
#include <binpick/hw/rsi.hpp>

namespace binpick::hw {

/// Counters of the link, for the log and the tests.
struct KukaLinkStats {
  std::uint64_t connections = 0;     // accepted from the controller
  std::uint64_t refused_peers = 0;   // connections from any other address, closed at once
  std::uint64_t frames = 0;          // <Rob> documents with an IPOC
  std::uint64_t answered = 0;        // <Sen> answers sent
  std::uint64_t empty_frames = 0;    // documents without IPOC (the first after connecting)
  std::uint64_t malformed = 0;       // documents that did not parse (not answered)
  std::uint64_t skipped = 0;         // older documents of a read that held several (not answered)
  std::uint64_t ipoc_backwards = 0;  // an IPOC not above the one before
  std::uint64_t overflows = 0;       // garbage longer than the framing buffer
  std::uint64_t silences = 0;        // the controller went quiet: the link was closed
  std::uint64_t send_failures = 0;   // an answer that could not be sent whole
  std::uint64_t gaps = 0;            // a <Rob> more than 2.5 cycles after the one before
  std::chrono::milliseconds longest_gap{0};  // the longest such gap (cell clock)
};

/// Answer latency of the cycle thread (from the read that completed a <Rob> to its <Sen> sent):
/// p50 and p99 over the last `count` answers (a ring of 16,384, about 200 s), max over every answer
/// of this driver.
struct LatencySummary {
  std::size_t count = 0;
  std::chrono::nanoseconds p50{}, p99{}, max{};
};

/// What the KUKA driver takes of the cell's configuration.
struct KukaRobotConfig {
  KukaLinkConfig link;                            // robot.kuka
  Pose X_FlangeTcp = Pose::Identity();            // calibration.X_FlangeTcp
  SafetyEnvelope safety;                          // every target is checked against it
  Joints home{};                                  // robot.home, rad
  double lin_speed_mps = 0.25;                    // robot.speeds.lin_speed_mps
  std::chrono::milliseconds pose_history{30000};  // robot.pose_history
  /// How long the controller may stay silent (wall time) before its link is closed; zero, ten of
  /// its cycles, as on the cell. The twin's controller, which runs the physics and the scanner
  /// inside its cycle, takes longer on a slow machine without being silent.
  std::chrono::milliseconds silence{0};

  static KukaRobotConfig From(const CellConfig& cfg);
};

/// hw::Robot on the cell.
///
/// - Configure binds robot.kuka.listen_address:port and starts the cycle thread; it accepts only
///   robot.kuka.controller_address and answers every <Rob> at once (no allocation, no blocking
///   wait in the cycle: a fixed framing buffer, stack buffers, try_lock hand-overs).
/// - The reactions: an empty first frame is skipped; two documents in one read answer the newest
///   (the older is late anyway) and count the other; a document that does not parse is counted
///   and not answered (the controller counts it late); an IPOC that does not increase is counted;
///   a controller silent for `silence` (ten cycles) has its connection closed; a peer from another
///   address is refused. Each is a line in the log, written by a housekeeping thread, never by the
///   cycle.
/// - Execute runs the handshake: parameters and command c, acknowledged with c, done with c + 1,
///   then 0 and back to 0. Targets are checked against the safety envelope and the joint limits
///   before anything is sent. A status the command does not expect, or a fault status, ends it with
///   kFault; a lost link with kDisconnected; the timeout and Stop() write 0, on which the KRL
///   program holds still.
/// - When a motion reports done, the pose in <Rob> must be the command's last pose (within
///   kDonePositionTolerance_m and kDoneAngleTolerance_rad), or the command ends with kFault: a
///   program that reports done before its motion has ended (the advance run) is caught here.
/// - Cartesian targets go with the Status and Turn of the configuration the PC checked.
/// Threading: as hw::Robot. Poses are published every cycle on the cell clock (host steady clock).
class KukaRobot final : public Robot {
 public:
  static constexpr double kDonePositionTolerance_m = 1e-3;
  static constexpr double kDoneAngleTolerance_rad = 0.5 * kPi / 180.0;
  KukaRobot(std::string name, KukaRobotConfig config, std::shared_ptr<const Clock> clock);
  ~KukaRobot() override;

  CommandResult Execute(const RobotCommand& command, std::chrono::milliseconds timeout) override;
  void Stop() override;
  Result<Done> AcknowledgeFault() override;
  RobotState LatestState() const override;
  PoseHistory PosesBetween(Timestamp begin, Timestamp end) const override;
  const Kr5Kinematics& Kinematics() const override;

  /// The port the server listens on (the configured one, or the one the system chose for 0).
  int Port() const;
  bool Connected() const;
  /// Waits (wall time) until the controller is connected and `answers` <Rob> have been answered;
  /// false after `timeout`.
  bool WaitConnected(std::chrono::milliseconds timeout, std::uint64_t answers = 5) const;
  KukaLinkStats LinkStats() const;
  LatencySummary Latency() const;
  /// How long the controller may stay silent before its connection is closed.
  std::chrono::milliseconds Silence() const;

 protected:
  void OnConfigure() override;
  void OnActivate() override;
  void OnDeactivate() override;
  void OnCleanup() override;

 private:
  struct Target;  // what the PC writes: $SEN_PREA[1..7, 9..12]

  void CycleLoop();
  void Serve(int client, const std::string& peer);
  void Answer(int client, const rsi::RobFrame& frame, Timestamp received,
              std::chrono::steady_clock::time_point read_at);
  /// A log line from the cycle thread (`warning`: a fault of the link; else information).
  void Event(bool warning, const char* format, ...) __attribute__((format(printf, 3, 4)));
  void DrainEvents();
  void SetTarget(const Target& t);
  std::optional<std::string> Check(const Pose& X_BaseTcp, const Joints& near) const;
  CommandResult Handshake(kuka::Command code, const Target& target,
                          std::chrono::milliseconds timeout,
                          const std::optional<Pose>& done_at = std::nullopt);

  // The link's state, its threads' rings, locks and counters (kuka_robot.cpp).
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::hw

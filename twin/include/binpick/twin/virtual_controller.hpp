// The virtual KUKA controller: plays the KRC on loopback. It runs krl/'s program through the KRL
// interpreter, executes its motions at the KR 5's speeds (twin::Motion), and speaks RSI to the
// PC's driver (hw::KukaRobot) like a KRC2 with RSI 2.x: it connects, sends a <Rob> every 12 ms of
// its clock, takes the PC's <Sen>, counts late answers and stops the program past the limit.
//
// RSI is an object graph, as on the KRC: ST_ETHERNET reads the XML configuration named in the
// call (from `rsi_config_dir`, the controller's INIT folder) and its <SEND>/<RECEIVE> elements
// decide what a <Rob> carries and what a <Sen> may set. A SEND element with INDX="k" carries the
// Ethernet object's input k: the value of whatever the program linked to it with ST_NEWLINK
// (ST_DIGIN of $IN, ST_DIGOUT of $OUT, ST_ANAIN of $ANIN), 0 when nothing is linked. A RECEIVE
// element with INDX="k" sets output k, which reaches $SEN_PREA / $SEN_PINT only through
// ST_MAP2SEN_PREA / ST_MAP2SEN_PINT. ST_SETPARAM sets the Ethernet object's late-packet limits
// (eERXmaxLatePackages in a row, eERXmaxLateInPercent of eERXmaxFieldOfView answers). Every ST_
// function returns an RSIERR. The XML's IP_NUMBER and PORT are checked for form; the twin
// connects to `pc_address`:`pc_port` (the PC's loopback server) instead.
//
// Modes: lock-step (the default) waits for each answer before the next cycle, so that a twin
// faster than real time moves the same way every run (a command's cycles do not depend on the
// machine's speed); while the arm stands and the PC commands nothing it cycles at the wall
// clock's pace (pace_idle). Real-time gives each answer the 12 ms of wall time and counts it
// late after that.
//
// The arm here is kinematic: the joints follow the interpolator, and the cup seals as soon as
// suction is on unless a hook says otherwise. A hook couples it to a world (the CellWorld).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/krl/interpreter.hpp>
#include <binpick/krl/krl.hpp>

namespace binpick::twin {

/// What the arm's world says after a cycle.
struct ArmFeedback {
  bool vacuum = false;  // the vacuum switch ($IN)
  /// Non-empty: the controller stops the arm and the program at once with this message, as the
  /// KRC's collision detection does.
  std::string stop;
};

struct VirtualControllerOptions {
  std::string pc_address = "127.0.0.1";     // the PC's server (robot.kuka.listen_address)
  int pc_port = 49152;                      // robot.kuka.port
  std::string local_address = "127.0.0.1";  // the address the controller connects from
  double cycle_s = 0.012;                   // RSI's interpolation cycle
  bool lock_step = true;
  /// Lock-step only: while the arm stands and the PC commands nothing, cycle at the wall clock's
  /// pace (the PC's thinking then takes its real time in simulated time, and no core is burnt
  /// cycling idle); off, idle cycles run as fast as the answers come.
  bool pace_idle = true;
  /// RSI's late-packet limits before the program sets them with ST_SETPARAM: more than
  /// `max_late` late answers in a row, or more than `max_late_percent` % of the last
  /// `field_of_view` answers, stop the program.
  int max_late = 10;
  double max_late_percent = 50.0;
  int field_of_view = 1000;
  /// The controller's INIT folder, where ST_ETHERNET finds its XML configuration.
  std::string rsi_config_dir;
  int vacuum_out = 1;  // $OUT of the suction valve (the .dat's VAC_OUT)
  int vacuum_in = 1;   // $IN of the vacuum switch (VAC_IN)
  /// Where the arm stands when the controller starts (default: the configured home).
  std::optional<hw::Joints> start_joints;
  /// Each cycle, on the controller's thread: the joints reached and whether suction is on; returns
  /// the vacuum switch and whether to stop. By default the cup seals at once.
  std::function<ArmFeedback(const hw::Joints& q, bool suction)> on_cycle;
};

class VirtualController final : public krl::Machine {
 public:
  VirtualController(const hw::CellConfig& config, VirtualControllerOptions options);
  ~VirtualController() override;

  /// Runs the program (and its .dat) on a thread of its own.
  void Start(krl::Module program, std::vector<krl::Module> data);
  /// Stops the program at its next cycle and joins the thread.
  void Stop();
  /// Why the program ended ("" while it runs).
  std::string Outcome() const;
  int LateAnswers() const { return late_total_.load(); }
  hw::Joints Joints() const;
  /// Fault injection: the network between the controller and the PC goes down for the next
  /// `cycles` cycles and comes back (RsiGraph::CutLink says what each side sees). Any thread.
  void CutLink(int cycles) { cut_link_ = cycles; }

  // krl::Machine
  bool Cycle() override;
  std::string Stopped() const override;
  double TimeS() const override { return time_s_; }
  int PlanMotion(const std::string& kind, const krl::Value& target, const std::string& frame,
                 const std::string& approximation) override;
  void StartMotion(int id) override;
  bool MotionDone() const override;
  bool InApproximationZone() const override;
  void Brake() override;
  krl::Value Read(const std::string& name, int index) override;
  void Write(const std::string& name, int index, const krl::Value& value) override;
  bool Call(const std::string& name, std::vector<krl::Value>& args, krl::Value* result) override;
  bool StopRequested() const override { return stop_.load(); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<int> late_total_{0};
  std::atomic<int> cut_link_{0};
  std::string stopped_;
  double time_s_ = 0.0;
  std::chrono::steady_clock::time_point next_tick_{};
};

}  // namespace binpick::twin

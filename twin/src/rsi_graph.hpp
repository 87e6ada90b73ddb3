// RSI's object graph and its Ethernet link, as the virtual controller plays them (the header of
// binpick/twin/virtual_controller.hpp says what is modelled). Internal to the twin: the
// controller owns one and calls it from its program thread only.
#pragma once

#include <chrono>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include <binpick/hw/kr5.hpp>
#include <binpick/hw/rsi.hpp>
#include <binpick/krl/krl.hpp>
#include <binpick/twin/virtual_controller.hpp>

namespace binpick::twin {

/// ST_SETPARAM's parameters of the Ethernet object (RSI's eERX enum, 1-based).
enum Eerx {
  kMaxLatePackages = 1,
  kMaxLateInPercent,
  kMaxFieldOfView,
  kFastCycle,
  kErrorFlag,
  kPrecision
};

/// The controller's I/O that RSI objects read and write.
struct RsiIo {
  std::map<int, bool>& in;      // $IN
  std::map<int, bool>& out;     // $OUT
  std::map<int, double>& sen;   // $SEN_PREA
  std::map<int, int>& sen_int;  // $SEN_PINT
};

class RsiGraph {
 public:
  RsiGraph(const VirtualControllerOptions& options, RsiIo io);
  ~RsiGraph();
  RsiGraph(const RsiGraph&) = delete;
  RsiGraph& operator=(const RsiGraph&) = delete;

  /// An ST_ function: true when `name` is one (its RSIERR in `result`, a created object's handle
  /// in args[0]); false when it is not RSI's. Throws krl::KrlError where a KRC stops the program.
  bool Call(const std::string& name, std::vector<krl::Value>& args, krl::Value* result);

  /// RSI is on (ST_ON).
  bool On() const { return on_; }
  /// RSI is on and its link is up.
  bool Running() const { return on_ && fd_ >= 0; }
  /// One exchange: a <Rob> with the arm at `q`, the PC's <Sen> into the Ethernet object's outputs
  /// and through the mapping objects into $SEN_. False when the link is gone or past the late
  /// limit (`why` says which). `cycle_began` (paced cycles) is for the late warning only.
  bool Exchange(const hw::Kr5Kinematics& kinematics, const hw::Joints& q, std::string* why,
                std::chrono::steady_clock::time_point cycle_began);
  /// Late answers in a row now.
  int LateInRow() const { return late_in_row_; }
  /// The command in the PC's last <Sen> (0: none).
  int PcCommand() const { return pc_command_; }
  /// Drops the link (the program ended, or the Ethernet object was deleted).
  void Close();
  /// A network outage for the next `cycles` exchanges (fault injection): the <Rob> documents are
  /// written but reach the PC only when the link is back, all at once as TCP delivers what it
  /// held; no answer arrives meanwhile, so each of those cycles counts late, and past the limit
  /// the program stops as on a KRC. The PC's values hold (RSI's HOLDON) while it lasts.
  void CutLink(int cycles) { outage_left_ = cycles; }

 private:
  struct Object {
    std::string type;  // ETHERNET, MAP2SEN_PREA, MAP2SEN_PINT, DIGIN, DIGOUT, ANAIN
    // DIGIN / DIGOUT / ANAIN: what it reads ($IN, $OUT, $ANIN), from which index, how wide (data
    // type 0 a bit, 1 a byte, 2 a word: groups from bit (index - 1) * 8 + 1).
    int index = 0;
    int width = 0;
    // MAP2SEN_*: the source object and its output, and the $SEN_ index written.
    int source = 0, source_output = 0, target = 0;
  };
  // An element of the Ethernet object's XML configuration.
  struct Element {
    std::string tag;  // DEF_RIst, Stat.Flag, Cmd.X ...
    std::string type;
    int index = 0;  // 0: INTERNAL
    bool hold = false;
  };
  struct Link {
    int from = 0, output = 0, to = 0, input = 0;
  };

  bool Connect();
  std::string LoadConfig(const std::string& name);
  double Output(int handle, int output);
  double Input(int k);
  std::string FormatRob(const hw::Kr5Kinematics& kinematics, const hw::Joints& q);
  bool TakeSen(std::string_view document, std::uint64_t expected);
  void Map();
  bool CountLate(bool late, std::string* why);

  const VirtualControllerOptions& o_;
  RsiIo io_;
  int fd_ = -1;
  bool on_ = false;
  std::map<int, Object> objects_;
  std::vector<Link> links_;
  int next_handle_ = 1;
  int ethernet_ = 0;  // the Ethernet object's handle (0: none)
  std::vector<Element> send_, receive_;
  std::string sen_type_;
  std::map<int, double> received_;  // the Ethernet object's outputs, by RECEIVE index
  int max_late_;
  double max_late_percent_;
  int field_of_view_;
  std::vector<bool> late_window_;  // the last field_of_view answers, true = late
  std::size_t window_next_ = 0;
  std::size_t window_late_ = 0;
  hw::rsi::Framer framer_{"</Sen>"};
  std::uint64_t ipoc_ = 1000;
  int late_in_row_ = 0;
  int outage_left_ = 0;
  std::string held_back_;  // <Rob> documents written during an outage, not yet delivered
  int pc_command_ = 0;
};

}  // namespace binpick::twin

// The cell controller: clears the boat. A state machine driven by typed events: every state's
// action returns an event saying what happened, and one pure function (Next) says where that
// leads, so that the whole flow is in one table and can be tested without devices:
//
//   Home -> LocateTube -> Scan -> Perceive -> Select -> Pick -> Place -> Monitor -> Select ...
//
// Scan takes the reference image at the camera home pose and sweeps the boat; Perceive finds the
// pellets; Select plans the next grasp of the queue (Bullet-checked, tilted if need be), or asks
// for a rescan when the queue is empty; Pick descends, seals and retreats; Place takes the held
// pellet past the tube's view (the mouth located again, the last placement confirmed) and drops it
// coaxially; Monitor images the boat from the camera home pose and drops the hypotheses where the
// image changed, or rescans when much changed. A scan that shows the boat empty ends the run. A
// pellet lost in transit is rescanned for; a collision, a device that stops answering, a tube
// mouth not found stop the run safely (the arm holds still) with a message.
//
// It talks to devices only through the hw interfaces.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <binpick/control/grasp_planner.hpp>
#include <binpick/hw/camera.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/profile_scanner.hpp>
#include <binpick/hw/robot.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>
#include <binpick/perception/fusion.hpp>
#include <binpick/perception/image.hpp>

namespace binpick::control {

// ---- States and events ------------------------------------------------------------------------

enum class CellState {
  kHome,
  kLocateTube,
  kScan,
  kPerceive,
  kSelect,
  kPick,
  kPlace,
  kMonitor,
  kCleared,  // end: the boat is empty
  kStopped,  // end: something the controller cannot fix; the arm holds still
};
std::string_view ToString(CellState state);

namespace event {
struct Done {};           // the state's work is done
struct BoatEmpty {};      // the scan shows nothing above the floor
struct QueueEmpty {};     // no hypothesis left that can be picked: rescan
struct GraspPlanned {};   // Select chose one
struct Picked {};         // the vacuum holds a pellet
struct SealFailed {};     // no vacuum after the descent (or it came off)
struct PickRefused {};    // the robot refused the pick (reach, envelope)
struct LostInTransit {};  // the vacuum dropped on the way: rescan
struct Placed {};         // released above the mouth
struct Disturbed {
  bool large = false;
};  // Monitor: what changed; large means rescan
struct Fault {
  std::string why;
};  // stop: collision, device silent, tube not found, ...
}  // namespace event

using CellEvent =
    std::variant<event::Done, event::BoatEmpty, event::QueueEmpty, event::GraspPlanned,
                 event::Picked, event::SealFailed, event::PickRefused, event::LostInTransit,
                 event::Placed, event::Disturbed, event::Fault>;
std::string Describe(const CellEvent& event);

/// The transition table: where an event in a state leads. An event a state does not expect is a
/// programming error: it leads to kStopped.
CellState Next(CellState state, const CellEvent& event);

// ---- Options and the report -------------------------------------------------------------------

struct ClearOptions {
  std::chrono::milliseconds command_timeout{60000};  // robot commands, cell clock
  std::chrono::milliseconds camera_timeout{2000};
  int max_scans = 60;               // stop (not cleared) after this many
  int max_fruitless_scans = 3;      // scans in a row after which nothing was picked: stop
  int max_attempts_per_pellet = 2;  // seal failures on one hypothesis before it is given up
  /// Changed pixels outside the picked pellet's own footprint, in pellet footprints, above which
  /// the scene counts as largely disturbed (rescan).
  double large_disturbance_pellets = 3.0;
  double tube_view_height_m = 0.2;  // the camera above the mouth
  /// A run that stops with a pellet on the cup puts it back where it was picked, the cup this
  /// much above its grasp pose at the release.
  double put_back_clearance_m = 0.003;
  /// A pellet stuck in the tube's mouth after a drop: this many tries to take it out (the laser
  /// over the mouth, a pick) and insert it again before the run stops.
  int max_jam_tries = 3;
  perception::DetectOptions detect;
  /// Used when the configuration's perception.fusion is on: each scan's detections refined with
  /// the reference image taken at the camera home pose right after the scan.
  perception::FusionOptions fusion;
  perception::ChangeOptions change;
  GraspOptions grasp;
};

struct ClearReport {
  bool cleared = false;
  std::string stop_reason;  // when not cleared
  int pellets_removed = 0;  // placed in the tube (released above it, the mouth then clear)
  int attempts = 0;         // pick commands sent
  int picks = 0;            // of those, with the vacuum holding
  int seal_failures = 0;
  int lost_in_transit = 0;
  int pick_refusals = 0;
  int grasps_rejected = 0;  // hypotheses no checked grasp was found for (skipped for now)
  int tilted_grasps = 0;
  int scans = 0;
  int hypotheses = 0;          // over all scans
  int hypotheses_dropped = 0;  // by disturbance monitoring
  int large_disturbances = 0;
  int placements_confirmed = 0;  // the mouth found clear after the drop
  // A pellet found stuck in the mouth after its drop: each such jam, the tries to take it out and
  // insert it again, the jams that ended with the pellet in the tube and the mouth clear, and
  // the others (the run stopped, or the pellet fell off the cup on the way and was rescanned).
  int jams = 0;
  int jam_tries = 0;
  int jams_recovered = 0;
  int jams_unrecovered = 0;
  std::vector<std::string> jam_outcomes;  // one line per jam: what was tried, how it ended
  bool fusion = false;                    // perception.fusion: detections refined with the image
  perception::FusionStats fusion_stats;   // over all scans, when fusion is on
  int robot_faults = 0;                   // robot faults other than a pellet lost in transit
  /// A stopped run and the pellet it had on the cup: "" none; else what became of it (put back
  /// into the boat where it was picked, or still on the cup and why).
  std::string held_pellet_at_stop;
  bool held_pellet_put_back = false;
  /// Who asked the run to stop ("" when nobody did), and the pauses asked for (from the web page).
  std::string stop_requested_by;
  int pauses = 0;
  double paused_s = 0.0;  // on the cell clock, holding still in a pause
  // Time on the cell clock, s.
  double scan_s = 0.0;
  double perception_s = 0.0;  // wall time of perception (detect, and fusion when on), s
  double motion_s = 0.0;      // robot commands other than the sweeps
  // ... of which: to the camera's poses (boat and tube), picks, drops, home.
  double camera_moves_s = 0.0;
  double pick_moves_s = 0.0;
  double drop_moves_s = 0.0;
  double camera_s = 0.0;
  double total_s = 0.0;
  double tube_offset_m = 0.0;        // of the located mouth from the nominal, horizontal
  double tube_laser_offset_m = 0.0;  // of the laser's mouth from the camera's, horizontal
  /// Where the drops of pellets held by their side aim off the mouth (x, y in the base, m), learnt
  /// from the jams they caused (zero when none did).
  Eigen::Vector2d side_drop_correction_m = Eigen::Vector2d::Zero();
  Eigen::Vector3d tube_mouth_Base = Eigen::Vector3d::Zero();
  std::vector<std::string> log;  // one line per event of note
};

/// What the controller shows while it runs (the clear command's progress line) and the pictures
/// it can make. All optional.
struct ClearObserver {
  std::function<void(const ClearReport&, CellState)> progress;  // after every state
  /// The first scan: its cloud and detections, and the reference image with its camera.
  std::function<void(const perception::Cloud&, const perception::DetectResult&, const hw::Image&,
                     const perception::CameraModel&)>
      first_scan;
  /// Every scan, once perceived: the cloud and what was detected in it.
  std::function<void(const perception::Cloud&, const perception::DetectResult&)> scanned;
  std::function<void(const hw::Image&, const perception::TubeMouth&)> tube_located;
  /// Every later view of the tube (before a drop, and at the end): the image, the mouth found in
  /// it and what changed against the first view; `clear` is the verdict.
  std::function<void(const hw::Image&, const perception::TubeMouth&, const perception::ImageChange&,
                     bool clear)>
      tube_checked;
  /// Every image of the boat from the camera home pose (after each scan and each pick).
  std::function<void(const hw::Image&)> boat_image;
  /// The grasp chosen for the next pick (its detection, pose and approach).
  std::function<void(const GraspPlan&)> grasp_planned;
};

struct CellDevices {
  hw::Robot& robot;
  hw::Camera& camera;
  hw::ProfileScanner& scanner;
};

class CellController {
 public:
  /// The devices must be active for Run().
  CellController(const hw::CellConfig& config, CellDevices devices, ClearOptions options = {},
                 ClearObserver observer = {});
  ~CellController();

  /// Clears the boat; returns the report (cleared or why not). Never throws for what the cell
  /// does (faults, timeouts, device errors end the run with stop_reason); binpick::Error only for
  /// programming errors.
  ClearReport Run();

  /// Ends Run() at the next state boundary (and stops the robot's current command): the arm holds
  /// still. `from` says who asked ("Ctrl-C", "the web page at 127.0.0.1:4711"); the log and the
  /// stop reason name it. Thread-safe, never blocks.
  void RequestStop(const std::string& from = "the program");

  /// Pauses after the current pick: the pellet in hand is placed and the boat imaged, then the
  /// arm holds still until Resume() or RequestStop(). Thread-safe, never blocks; a pause already
  /// asked for, or a resume with no pause, does nothing but say so in the log.
  void RequestPause(const std::string& from);
  void Resume(const std::string& from);
  /// Asked to pause (and not resumed since); Waiting() says whether it already holds.
  bool PauseRequested() const;
  bool Waiting() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::control

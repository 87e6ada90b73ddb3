#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>

#include <binpick/control/boat_scan.hpp>
#include <binpick/control/cell_controller.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/perception/tube_rim.hpp>

namespace binpick::control {

std::string_view ToString(CellState state) {
  switch (state) {
    case CellState::kHome:
      return "home";
    case CellState::kLocateTube:
      return "locate tube";
    case CellState::kScan:
      return "scan";
    case CellState::kPerceive:
      return "perceive";
    case CellState::kSelect:
      return "select";
    case CellState::kPick:
      return "pick";
    case CellState::kPlace:
      return "place";
    case CellState::kMonitor:
      return "monitor";
    case CellState::kCleared:
      return "cleared";
    case CellState::kStopped:
      return "stopped";
  }
  return "?";
}

namespace {
template <class... F>
struct Overloaded : F... {
  using F::operator()...;
};
template <class... F>
Overloaded(F...) -> Overloaded<F...>;

// The tube's mouth counts as clear when its rim's edge is found on this fraction of the rays at
// least, when it is first located (a clear mouth in the twin: the edge on all of them).
constexpr double kClearMouthRays = 0.9;
}  // namespace

std::string Describe(const CellEvent& e) {
  return std::visit(
      Overloaded{[](const event::Done&) -> std::string { return "done"; },
                 [](const event::BoatEmpty&) -> std::string { return "boat empty"; },
                 [](const event::QueueEmpty&) -> std::string { return "queue empty"; },
                 [](const event::GraspPlanned&) -> std::string { return "grasp planned"; },
                 [](const event::Picked&) -> std::string { return "picked"; },
                 [](const event::SealFailed&) -> std::string { return "seal failed"; },
                 [](const event::PickRefused&) -> std::string { return "pick refused"; },
                 [](const event::LostInTransit&) -> std::string { return "lost in transit"; },
                 [](const event::Placed&) -> std::string { return "placed"; },
                 [](const event::Disturbed& d) -> std::string {
                   return d.large ? "largely disturbed" : "disturbance checked";
                 },
                 [](const event::Fault& f) -> std::string { return "fault: " + f.why; }},
      e);
}

CellState Next(CellState s, const CellEvent& e) {
  using S = CellState;
  if (std::holds_alternative<event::Fault>(e)) return S::kStopped;
  auto is = [&](auto tag) { return std::holds_alternative<decltype(tag)>(e); };
  switch (s) {
    case S::kHome:
      if (is(event::Done{})) return S::kLocateTube;
      break;
    case S::kLocateTube:
      if (is(event::Done{})) return S::kScan;
      break;
    case S::kScan:
      if (is(event::Done{})) return S::kPerceive;
      if (is(event::BoatEmpty{})) return S::kCleared;
      if (is(event::LostInTransit{})) return S::kScan;  // a jam's pellet lost: scanned again
      break;
    case S::kPerceive:
      if (is(event::Done{})) return S::kSelect;
      if (is(event::QueueEmpty{})) return S::kScan;
      break;
    case S::kSelect:
      if (is(event::GraspPlanned{})) return S::kPick;
      if (is(event::QueueEmpty{})) return S::kScan;
      break;
    case S::kPick:
      if (is(event::Picked{})) return S::kPlace;
      if (is(event::SealFailed{})) return S::kMonitor;  // the attempt may have moved pellets
      if (is(event::PickRefused{})) return S::kSelect;
      break;
    case S::kPlace:
      if (is(event::Placed{})) return S::kMonitor;
      if (is(event::LostInTransit{})) return S::kScan;
      break;
    case S::kMonitor:
      if (const auto* d = std::get_if<event::Disturbed>(&e))
        return d->large ? S::kScan : S::kSelect;
      break;
    case S::kCleared:
    case S::kStopped:
      break;
  }
  return S::kStopped;
}

// ---- The controller ---------------------------------------------------------------------------

struct CellController::Impl {
  hw::CellConfig cfg;
  CellDevices dev;
  ClearOptions options;
  ClearObserver observer;
  GraspPlanner planner;
  // Grasps on a pellet stuck in the tube's mouth, made once the mouth is located: without the
  // tube (the planner's solid post would hold the pellet's lower end inside it), and without a
  // scene there (the planner's scene is the boat's interior): the pick from the mouth is checked
  // for reach and against the boat only, its approach along the gripped surface's normal.
  std::optional<GraspPlanner> mouth_planner;
  ClearReport report;
  std::atomic<bool> stop_requested{false};
  // Requests from other threads (the web page, a signal): the lines they log wait here for the
  // controller's thread, which alone writes the report.
  mutable std::mutex requests_mutex;
  std::condition_variable requests_changed;
  std::vector<std::string> pending_lines;
  std::string stop_from;
  bool pause_requested = false;
  std::string pause_from;
  std::atomic<bool> waiting{false};

  struct Hypothesis {
    perception::Detection detection;
    int attempts = 0;
    bool done = false;  // picked, given up or dropped
  };
  std::vector<Hypothesis> queue;
  perception::Cloud cloud;
  std::size_t current = 0;  // the hypothesis being picked
  std::optional<GraspPlan> grasp;
  hw::Image reference;  // the boat from the camera home pose, as it is now
  perception::CameraModel home_camera;
  hw::Image tube_reference;  // the tube's mouth, clear
  int tube_reference_edges = 0;
  perception::CameraModel tube_camera;
  hw::Pose X_BaseTcp_tube_view = hw::Pose::Identity();
  Eigen::Vector3d mouth = Eigen::Vector3d::Zero();         // where the drops aim
  Eigen::Vector3d mouth_camera = Eigen::Vector3d::Zero();  // as the camera found it
  hw::CommandResult last_move;                             // the last robot command's result
  bool pellet_on_cup = false;      // a pick began and its pellet has not left the cup since
  bool placement_pending = false;  // a pellet dropped, the mouth not yet seen clear since
  int scans_without_pick = 0;
  bool picked_since_scan = false;
  // A pellet held by its side is dropped with the tool level, where an uncalibrated arm is off
  // from where it was upright over the mouth for the laser (by a millimetre on a KR 5): the drops
  // by a side aim this much off the mouth, learnt from the jams they cause (see LearnFromJam).
  Eigen::Vector2d side_drop_correction = Eigen::Vector2d::Zero();
  bool last_drop_by_side = false;
  int side_jams_learnt = 0;
  bool jam_pellet_lost = false;      // a stuck pellet taken out fell off the cup on its way back in
  bool held_from_mouth = false;      // the pellet on the cup was taken out of the tube's mouth
  std::atomic<double> start_s{0.0};  // read by the requests' log lines from other threads
  bool stopped_on_request = false;   // the run ended because a stop was asked for, not by a fault

  Impl(const hw::CellConfig& c, CellDevices d, ClearOptions o, ClearObserver obs)
      : cfg(c),
        dev(d),
        options(std::move(o)),
        observer(std::move(obs)),
        planner(c, options.grasp) {}

  double Now() const { return hw::ToSeconds(dev.robot.LatestState().stamp); }

  // A line from another thread: logged now, and in the report at the controller's next step.
  void LogFromElsewhere(const std::string& line) {
    spdlog::info("clear: {}", line);
    char t[32];
    std::snprintf(t, sizeof t, "%8.2f s ", Now() - start_s);
    pending_lines.push_back(t + line);  // requests_mutex held by the caller
  }

  void TakePendingLines() {
    std::lock_guard lock(requests_mutex);
    for (std::string& line : pending_lines) report.log.push_back(std::move(line));
    pending_lines.clear();
  }

  // Between two pellets: holds still while a pause is asked for (until resumed or stopped);
  // true when it did.
  bool HoldWhilePaused() {
    std::unique_lock lock(requests_mutex);
    if (!pause_requested || stop_requested) return false;
    ++report.pauses;
    const double t0 = Now();
    {
      char t[32];
      std::snprintf(t, sizeof t, "%8.2f s ", t0 - start_s);
      pending_lines.push_back(std::string(t) + "paused: the arm holds still at " +
                              hw::FormatKuka(hw::ToKuka(dev.robot.LatestState().X_BaseTcp)));
      spdlog::info("clear: paused: the arm holds still");
    }
    waiting = true;
    lock.unlock();
    Notify("the progress line", [&] {
      TakePendingLines();
      if (observer.progress) observer.progress(report, CellState::kSelect);
    });
    lock.lock();
    requests_changed.wait(lock, [&] { return !pause_requested || stop_requested.load(); });
    waiting = false;
    lock.unlock();
    report.paused_s += Now() - t0;
    return true;
  }

  void Log(const std::string& line) {
    TakePendingLines();
    char t[32];
    std::snprintf(t, sizeof t, "%8.2f s ", Now() - start_s);
    report.log.push_back(t + line);
    spdlog::info("clear: {}", line);
  }

  // Runs a robot command, timing it as motion; a result that is neither done nor a refusal is a
  // fault event unless `allow` says otherwise.
  hw::CommandResult Move(const hw::RobotCommand& command, double* clock_s = nullptr) {
    if (stop_requested) {
      hw::CommandResult stopped;
      stopped.status = hw::CommandStatus::kStopped;
      stopped.detail = "stopped on request";
      stopped.state = dev.robot.LatestState();
      last_move = stopped;
      return stopped;
    }
    const double t0 = Now();
    hw::CommandResult r = dev.robot.Execute(command, options.command_timeout);
    last_move = r;
    if (r.status == hw::CommandStatus::kFault && !r.vacuum_lost) ++report.robot_faults;
    const double dt = Now() - t0;
    (clock_s ? *clock_s : report.motion_s) += dt;
    if (std::holds_alternative<hw::CameraPoseCommand>(command)) report.camera_moves_s += dt;
    if (std::holds_alternative<hw::PickCommand>(command)) report.pick_moves_s += dt;
    if (std::holds_alternative<hw::DropCommand>(command)) report.drop_moves_s += dt;
    return r;
  }

  static event::Fault RobotFault(const std::string& what, const hw::CommandResult& r) {
    return {what + ": robot " + std::string(hw::ToString(r.status)) + ": " + r.detail};
  }

  hw::Image Grab() {
    const double t0 = Now();
    hw::Image image = dev.camera.Grab(options.camera_timeout);
    report.camera_s += Now() - t0;
    return image;
  }

  // What an observer (pictures, progress) fails at is logged; it does not stop the cell.
  void Notify(const char* what, const std::function<void()>& call) {
    try {
      call();
    } catch (const std::exception& e) {
      spdlog::warn("clear: {} failed: {}", what, e.what());
    }
  }

  // ---- The states' actions ----

  CellEvent Home() {
    const hw::CommandResult r = Move(hw::HomeCommand{});
    if (!r.Ok()) return RobotFault("home", r);
    return event::Done{};
  }

  CellEvent LocateTube() {
    X_BaseTcp_tube_view =
        planner.CameraLookingDownAt(cfg.tube.X_BaseTube.translation(), options.tube_view_height_m);
    planner.SetTubeView(X_BaseTcp_tube_view);
    const hw::CommandResult r = Move(hw::CameraPoseCommand{X_BaseTcp_tube_view});
    if (!r.Ok()) return RobotFault("to the tube's view", r);
    tube_camera = perception::CameraAt(cfg, r.state.X_BaseTcp);
    hw::Image image = Grab();
    const perception::TubeMouth m = perception::LocateTubeMouth(image, tube_camera, cfg.tube);
    Notify("the tube's picture", [&] {
      if (observer.tube_located) observer.tube_located(image, m);
    });
    if (!m.found) {
      char within[32];
      std::snprintf(within, sizeof within, "%.1f", cfg.tube.mouth_uncertainty_m * 1e3);
      return event::Fault{"the tube's mouth was not found within " + std::string(within) +
                          " mm of its nominal position: " + m.why_not +
                          "; check that nothing lies on the mouth, then the tube and "
                          "tube.X_BaseTube"};
    }
    // Clear at the start too: a pellet left on the mouth hides part of its rim, and every later
    // check compares with this view.
    const int rays = perception::TubeSearchOptions{}.rays;
    if (m.edge_points < kClearMouthRays * rays) {
      return event::Fault{"the tube's mouth is not clear: its edge was found on " +
                          std::to_string(m.edge_points) + " of " + std::to_string(rays) +
                          " rays (something lies on it or sticks out of it); clear the tube"};
    }
    mouth_camera = m.centre_Base;
    mouth = m.centre_Base;
    // Then the laser over it, from near where the arm drops: the bore's edge in the arm's own
    // frame there (an uncalibrated arm is off by a millimetre or two, and differently at the
    // camera's view 200 mm above).
    {
      const double t0 = Now();
      const BoatScan rim_scan =
          ScanBoat(dev.robot, dev.scanner, cfg,
                   PlanMouthScan(cfg, dev.scanner.Info(), mouth_camera), options.command_timeout);
      report.scan_s += Now() - t0;
      const perception::TubeRim rim = perception::FitTubeRim(rim_scan.cloud, mouth_camera,
                                                             cfg.tube.inner_diameter_m / 2, 0.003);
      char text[260];
      if (rim.found) {
        mouth = rim.centre_Base;
        std::snprintf(text, sizeof text,
                      "the laser puts the mouth at X %.2f Y %.2f Z %.2f mm, %.2f mm from the "
                      "camera's (bore %.2f mm, edge on %d of %d rays, fit %.3f mm)",
                      mouth.x() * 1e3, mouth.y() * 1e3, mouth.z() * 1e3,
                      (mouth - mouth_camera).head<2>().norm() * 1e3, 2 * rim.radius_m * 1e3,
                      rim.edge_points, rim.rays, rim.fit_rms_m * 1e3);
        report.tube_laser_offset_m = (mouth - mouth_camera).head<2>().norm();
      } else {
        std::snprintf(text, sizeof text,
                      "the laser did not find the bore's edge (%s): the drops aim at the "
                      "camera's mouth",
                      rim.why_not.c_str());
      }
      Log(text);
    }
    planner.SetTubeMouth(mouth);
    {
      hw::CellConfig around = cfg;
      around.tube.X_BaseTube.translation().z() -= 100.0;  // out of the way, far below the floor
      GraspOptions by_an_end = options.grasp;
      by_an_end.end_face_first = true;  // inserted again with the tool upright (see there)
      mouth_planner.emplace(around, by_an_end);
      mouth_planner->SetTubeView(X_BaseTcp_tube_view);
    }
    tube_reference = std::move(image);
    tube_reference_edges = m.edge_points;
    report.tube_mouth_Base = mouth;
    report.tube_offset_m = m.offset_m;
    char line[224];
    std::snprintf(
        line, sizeof line,
        "the camera found the tube's mouth at X %.2f Y %.2f mm, %.2f mm from nominal (bore %.2f "
        "mm, fit %.3f mm, its edge on %d of %d rays)",
        mouth_camera.x() * 1e3, mouth_camera.y() * 1e3, m.offset_m * 1e3, 2 * m.radius_m * 1e3,
        m.fit_rms_m * 1e3, m.edge_points, rays);
    Log(line);
    return event::Done{};
  }

  // The tube's mouth seen again from its view pose: still found where it was, and clear (no
  // pellet on its rim or stuck in it); confirms the last placement.
  // `stuck`, when given, says whether the problem is something on or in the mouth (a pellet
  // stuck there), rather than the mouth not found where it was.
  std::optional<event::Fault> CheckMouth(bool* stuck = nullptr) {
    if (stuck) *stuck = false;
    const hw::CommandResult r = Move(hw::CameraPoseCommand{X_BaseTcp_tube_view});
    if (!r.Ok()) return RobotFault("to the tube's view", r);
    const hw::Image image = Grab();
    const perception::TubeMouth m = perception::LocateTubeMouth(image, tube_camera, cfg.tube);
    std::string problem;
    perception::ImageChange change;
    if (!m.found) {
      // Where it was found before, from the same pose: most likely something covers it.
      problem = "the tube's mouth is no longer found: " + m.why_not;
      if (stuck) *stuck = true;
    } else if ((m.centre_Base - mouth_camera).head<2>().norm() > 0.001) {
      problem = "the tube's mouth moved by " +
                std::to_string((m.centre_Base - mouth_camera).head<2>().norm() * 1e3) + " mm";
    } else if (m.edge_points < tube_reference_edges - 0.1 * perception::TubeSearchOptions{}.rays) {
      // Its whole rim as in the first view: a pellet on the mouth, or sticking out of it, hides
      // part of the bore's edge. (The intensities are not compared: the held pellet's shadow
      // falls on the rim differently every time.)
      problem = "the tube's mouth is not clear: its edge was found on " +
                std::to_string(m.edge_points) + " rays, against " +
                std::to_string(tube_reference_edges) + " when it was first located";
      change = perception::CompareImages(tube_reference, image, options.change);
      if (stuck) *stuck = true;
    }
    Notify("the tube's picture", [&] {
      if (observer.tube_checked) observer.tube_checked(image, m, change, problem.empty());
    });
    if (!problem.empty()) {
      return event::Fault{placement_pending ? "after the last drop, " + problem : problem};
    }
    if (placement_pending) {
      ++report.placements_confirmed;
      placement_pending = false;
    }
    return std::nullopt;
  }

  CellEvent Scan() {
    if (report.scans >= options.max_scans) {
      return event::Fault{"gave up after " + std::to_string(report.scans) + " scans"};
    }
    if (!picked_since_scan && report.scans > 0) {
      if (++scans_without_pick >= options.max_fruitless_scans) {
        return event::Fault{std::to_string(scans_without_pick) +
                            " scans in a row without a pick; what is left cannot be picked"};
      }
    } else {
      scans_without_pick = 0;
    }
    picked_since_scan = false;
    const double t0 = Now();
    const std::vector<hw::ScanCommand> plan = DefaultBoatScan(cfg, dev.scanner.Info());
    BoatScan scan = ScanBoat(dev.robot, dev.scanner, cfg, plan, options.command_timeout);
    report.scan_s += Now() - t0;
    // Up from the sweep's end (the cup just above a wall) to the camera home pose: the reference
    // image of the boat as scanned, and where every pick starts from.
    const hw::CommandResult r = Move(hw::CameraPoseCommand{cfg.robot.X_BaseTcp_camera_home});
    if (!r.Ok()) return RobotFault("to the camera home pose", r);
    home_camera = perception::CameraAt(cfg, r.state.X_BaseTcp);
    reference = Grab();
    Notify("the boat's image", [&] {
      if (observer.boat_image) observer.boat_image(reference);
    });
    ++report.scans;
    cloud = std::move(scan.cloud);
    const EmptinessCheck empty = CheckEmpty(cloud, cfg.boat);
    char line[200];
    std::snprintf(line, sizeof line,
                  "scan %d: %zu points, %.0f mm^2 above the floor (highest %.1f mm), %.0f%% of "
                  "the floor seen",
                  report.scans, cloud.points_m.size(), empty.occupied_area_m2 * 1e6,
                  empty.highest_m * 1e3, empty.seen_fraction * 100);
    Log(line);
    if (empty.empty) {
      if (placement_pending) {
        if (std::optional<event::Fault> f = ConfirmDrop()) return *f;
        if (jam_pellet_lost) {  // it fell somewhere on the way: found by the next scan
          jam_pellet_lost = false;
          return event::LostInTransit{};
        }
      }
      return event::BoatEmpty{};
    }
    return event::Done{};
  }

  CellEvent Perceive() {
    perception::DetectResult result =
        perception::Detect(cloud, cfg.boat, cfg.pellet, options.detect);
    report.perception_s += result.latency_s;
    std::string fused;
    if (cfg.perception.fusion) {
      // The reference image was taken at the camera home pose right after this scan: the same
      // pile, seen from where home_camera says.
      const auto t0 = std::chrono::steady_clock::now();
      perception::FusionStats st;
      result = perception::Fuse(result, reference, home_camera, cfg.pellet, options.fusion, &st);
      const double fusion_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      report.perception_s += fusion_s;
      AddFusionStats(report.fusion_stats, st);
      fused = "; fusion in " + std::to_string(static_cast<int>(fusion_s * 1e3)) +
              " ms: " + perception::DescribeFusion(st);
    }
    queue.clear();
    for (const perception::Detection& d : result.detections) queue.push_back({d, 0, false});
    report.hypotheses += static_cast<int>(queue.size());
    planner.SetScene(cloud);
    Notify("the first scan's pictures", [&] {
      if (report.scans == 1 && observer.first_scan)
        observer.first_scan(cloud, result, reference, home_camera);
    });
    Notify("the scan's record", [&] {
      if (observer.scanned) observer.scanned(cloud, result);
    });
    Log(std::to_string(queue.size()) + " pellets detected in " +
        std::to_string(static_cast<int>(result.latency_s * 1e3)) + " ms" + fused +
        (queue.empty() ? ": " + result.empty_reason : ""));
    if (queue.empty()) return event::QueueEmpty{};
    return event::Done{};
  }

  CellEvent Select() {
    const hw::Joints q_now = dev.robot.LatestState().joints;
    for (std::size_t i = 0; i < queue.size(); ++i) {
      Hypothesis& h = queue[i];
      if (h.done) continue;
      Result<GraspPlan, GraspRejection> plan = planner.PlanGrasp(h.detection, q_now);
      if (plan) {
        current = i;
        grasp = std::move(*plan);
        Notify("the grasp's record", [&] {
          if (observer.grasp_planned) observer.grasp_planned(*grasp);
        });
        return event::GraspPlanned{};
      }
      ++report.grasps_rejected;
      h.done = true;  // skipped for now: the next scan sees it again
      const perception::Detection& d = h.detection;
      char line[240];
      std::snprintf(line, sizeof line, "skipped the %s pellet at X %.1f Y %.1f Z %.1f mm: %s",
                    std::string(hw::ToString(d.posture)).c_str(), d.centre_Base.x() * 1e3,
                    d.centre_Base.y() * 1e3, d.centre_Base.z() * 1e3, plan.Error().why.c_str());
      Log(line);
    }
    return event::QueueEmpty{};
  }

  CellEvent Pick() {
    Hypothesis& h = queue[current];
    {
      const perception::Detection& d = h.detection;
      char line[240];
      std::snprintf(line, sizeof line,
                    "pick %d: the %s pellet at X %.1f Y %.1f Z %.1f mm, grasp %s, tilt %.0f deg, "
                    "approach %.0f mm",
                    report.attempts + 1, std::string(hw::ToString(d.posture)).c_str(),
                    d.centre_Base.x() * 1e3, d.centre_Base.y() * 1e3, d.centre_Base.z() * 1e3,
                    hw::FormatKuka(hw::ToKuka(grasp->X_BaseTcp_grasp)).c_str(), grasp->tilt_deg,
                    grasp->approach_m * 1e3);
      Log(line);
    }
    pellet_on_cup = true;  // from the pick on, a pellet may be on the cup
    const hw::CommandResult r = Move(hw::PickCommand{grasp->X_BaseTcp_grasp, grasp->approach_m});
    if (r.status != hw::CommandStatus::kRefused) {
      ++h.attempts;
      ++report.attempts;
      if (grasp->tilt_deg > 0) ++report.tilted_grasps;
    }
    if (r.status == hw::CommandStatus::kRefused) {
      pellet_on_cup = false;
      ++report.pick_refusals;
      h.done = true;
      Log("pick refused: " + r.detail);
      return event::PickRefused{};
    }
    if (!r.Ok()) return RobotFault("pick", r);
    if (!r.state.vacuum) {
      pellet_on_cup = false;
      ++report.seal_failures;
      if (h.attempts >= options.max_attempts_per_pellet) h.done = true;
      Log("no vacuum after the pick (attempt " + std::to_string(h.attempts) + ")");
      return event::SealFailed{};
    }
    ++report.picks;
    pellet_on_cup = true;
    h.done = true;
    picked_since_scan = true;
    planner.RemoveFromScene(h.detection);
    return event::Picked{};
  }

  CellEvent LostInTransit(const std::string& detail) {
    ++report.lost_in_transit;
    pellet_on_cup = false;
    Log("pellet lost in transit (" + detail + "); rescanning to find it");
    if (const Result<Done> ack = dev.robot.AcknowledgeFault(); !ack) {
      return event::Fault{"the robot's fault after losing a pellet cannot be cleared: " +
                          ack.Error()};
    }
    return event::LostInTransit{};
  }

  CellEvent Place() {
    // Past the tube's view: the mouth seen again (and the last pellet seen gone into it).
    bool stuck = false;
    if (std::optional<event::Fault> f = CheckMouth(&stuck)) {
      // The robot faults at once when the vacuum drops on the way.
      if (last_move.status == hw::CommandStatus::kFault && last_move.vacuum_lost)
        return LostInTransit("on the way to the tube's view at " +
                             hw::FormatKuka(hw::ToKuka(last_move.state.X_BaseTcp)) + ": " +
                             last_move.detail);
      // The switch off at the view, the pellet gone: that, not the mouth, is the news.
      if (!dev.robot.LatestState().vacuum)
        return LostInTransit("the vacuum switch was off at the tube's view");
      // Something stuck on or in the mouth with a pellet on the cup: that pellet goes back into
      // the boat where it was picked (the next scan finds it again), then the mouth is cleared
      // as after a jam of the cell's own.
      if (stuck && options.max_jam_tries > 0) {
        Log(f->why + ", a pellet on the cup: it goes back into the boat first");
        const std::string failed = ReleaseWherePicked();
        if (!failed.empty()) return event::Fault{f->why + "; and a pellet " + failed};
        grasp.reset();  // that pellet is in the boat again (or fell): no longer the one held
        if (std::optional<event::Fault> j = RecoverJam(f->why)) return *j;
        // The boat has a pellet where the scan's scene (and the queue) no longer has one: scanned
        // again.
        Log("rescanning: the pellet put back is not in the last scan's scene");
        return event::LostInTransit{};
      }
      return *f;
    }
    // The pellet still on the cup (the vacuum switch), whatever the robot made of it.
    if (!dev.robot.LatestState().vacuum) {
      return LostInTransit("the vacuum switch was off at the tube's view");
    }
    const Result<DropPlan> drop =
        planner.PlanDrop(*grasp, DropAim(*grasp), dev.robot.LatestState().joints);
    if (!drop) {
      return event::Fault{"no drop pose into the tube for the held pellet: " + drop.Error() +
                          " (the pellet is still on the cup)"};
    }
    const hw::CommandResult r = Move(hw::DropCommand{drop->X_BaseTcp, drop->approach_m});
    if (r.status == hw::CommandStatus::kFault && r.vacuum_lost) {
      return LostInTransit("in the drop at " + hw::FormatKuka(hw::ToKuka(r.state.X_BaseTcp)) +
                           ": " + r.detail);
    }
    if (!r.Ok()) return RobotFault("drop", r);
    pellet_on_cup = false;
    ++report.pellets_removed;
    placement_pending = true;
    // The mouth is seen again at the tube's view before the next drop (a pellet stuck in it found
    // there has the pellet then on the cup put back first), or at the end: not at once, which
    // would cost every pellet a move for what is rare.
    return event::Placed{};
  }

  static bool HeldBySide(const GraspPlan& g) {
    return std::abs(g.X_TcpPellet.linear().col(2).z()) < std::cos(hw::DegToRad(45.0));
  }

  // Where a drop of this grasp aims its pellet's axis: the mouth, and for a side grip the
  // correction learnt so far.
  Eigen::Vector3d DropAim(const GraspPlan& g) {
    last_drop_by_side = HeldBySide(g);
    Eigen::Vector3d aim = mouth;
    if (last_drop_by_side) aim.head<2>() += side_drop_correction;
    return aim;
  }

  // A pellet dropped off the bore's axis lands with its lower end on the rim on that side and
  // tips the other way: found stuck, its centre lies off the mouth opposite the drop's error. A
  // jam after a side drop moves the side drops' aim a step towards where the stuck pellet lies
  // (the laser sees both in one sweep), at most 2 mm from the mouth. (On the KR 5 of
  // scenes/cell-as-built.yaml a level tool over the mouth stands 0.5 to 1 mm off, the same way
  // for every turn of it, from where the arm was upright over the mouth for the laser.)
  void LearnFromJam(const perception::Detection& stuck) {
    if (!last_drop_by_side) return;
    last_drop_by_side = false;  // once per drop: a later try without a drop learns nothing more
    const Eigen::Vector2d off = stuck.centre_Base.head<2>() - mouth.head<2>();
    if (off.norm() < 0.0005) return;
    // Steps that shrink as the jams add up (0.6 mm, then 0.6 / sqrt(n)): the first jams move the
    // aim most, later ones settle it.
    ++side_jams_learnt;
    const double step = 0.0006 / std::sqrt(static_cast<double>(side_jams_learnt));
    side_drop_correction += step * off.normalized();
    if (side_drop_correction.norm() > 0.002)
      side_drop_correction *= 0.002 / side_drop_correction.norm();
    report.side_drop_correction_m = side_drop_correction;
    char text[160];
    std::snprintf(text, sizeof text,
                  "the drops by a side now aim X %+.2f Y %+.2f mm off the mouth (learnt from the "
                  "stuck pellet %.1f mm from it)",
                  side_drop_correction.x() * 1e3, side_drop_correction.y() * 1e3, off.norm() * 1e3);
    Log(text);
  }

  // After the last drop, from the tube's view, the cup free: the mouth clear confirms the
  // placement; a pellet stuck in it is a jam, dealt with by RecoverJam.
  std::optional<event::Fault> ConfirmDrop() {
    bool stuck = false;
    std::optional<event::Fault> f = CheckMouth(&stuck);
    if (!f || !stuck || options.max_jam_tries <= 0) return f;
    return RecoverJam(f->why);
  }

  std::optional<event::Fault> RecoverJam(const std::string& seen) {
    ++report.jams;
    Log("jam: " + seen + "; taking the pellet out of the mouth to insert it again");
    std::string tried;
    for (int t = 1; t <= options.max_jam_tries; ++t) {
      ++report.jam_tries;
      std::string why;
      bool lost = false;
      std::optional<event::Fault> failed;
      try {
        failed = TryUnjam(&why, &lost);
      } catch (const std::exception& e) {  // a device that failed: the run cannot go on
        failed = event::Fault{std::string("clearing the jam: ") + e.what()};
      }
      if (std::optional<event::Fault> f = failed) {
        report.jam_outcomes.push_back("jam " + std::to_string(report.jams) + ": try " +
                                      std::to_string(t) + " ended the run: " + f->why);
        ++report.jams_unrecovered;
        return f;
      }
      tried += (tried.empty() ? "" : "; ") + std::string("try ") + std::to_string(t) + ": " + why;
      if (lost) {  // not placed after all: the jam's pellet is not in the tube
        placement_pending = false;
        --report.pellets_removed;
        jam_pellet_lost = true;
      }
      bool still_stuck = false;
      std::optional<event::Fault> check;
      try {
        check = CheckMouth(&still_stuck);
      } catch (const std::exception& e) {
        ++report.jams_unrecovered;
        report.jam_outcomes.push_back("jam " + std::to_string(report.jams) + ": " + e.what());
        return event::Fault{std::string("clearing the jam: ") + e.what()};
      }
      if (!check && lost) {
        ++report.jams_unrecovered;
        report.jam_outcomes.push_back("jam " + std::to_string(report.jams) +
                                      ": the pellet was lost on the way (" + tried + ")");
        Log("jam: the mouth is clear, the pellet lost on the way");
        return std::nullopt;
      }
      if (!check) {
        ++report.jams_recovered;
        report.jam_outcomes.push_back("jam " + std::to_string(report.jams) + ": cleared after " +
                                      std::to_string(t) + (t == 1 ? " try (" : " tries (") + tried +
                                      ")");
        Log("jam cleared: " + why + "; the mouth is clear");
        return std::nullopt;
      }
      if (!still_stuck) {
        ++report.jams_unrecovered;
        report.jam_outcomes.push_back("jam " + std::to_string(report.jams) + ": " + check->why);
        return check;
      }
      Log("jam: try " + std::to_string(t) + " (" + why + ") left the mouth not clear");
    }
    ++report.jams_unrecovered;
    report.jam_outcomes.push_back("jam " + std::to_string(report.jams) + ": not cleared (" + tried +
                                  ")");
    return event::Fault{
        "a pellet is stuck in the tube's mouth: " + std::to_string(options.max_jam_tries) +
        " tries to take it out and insert it again did not clear it (" + tried +
        "); take it out by hand"};
  }

  // One try at a jam: the laser over the mouth, the stuck pellet found in its cloud, picked and
  // dropped into the tube again, coaxial with the mouth as located (its pose on the cup now known
  // from the scan). Says in `why` what it did; a fault only when the run cannot go on.
  std::optional<event::Fault> TryUnjam(std::string* why, bool* lost) {
    const double t0 = Now();
    const std::vector<hw::ScanCommand> plan = PlanMouthScan(cfg, dev.scanner.Info(), mouth);
    BoatScan scan = ScanBoat(dev.robot, dev.scanner, cfg, plan, options.command_timeout);
    report.scan_s += Now() - t0;
    const hw::BoatConfig region = MouthRegion(cfg, mouth);
    perception::DetectResult found =
        perception::Detect(scan.cloud, region, cfg.pellet, options.detect);
    report.perception_s += found.latency_s;
    if (found.detections.empty()) {
      *why = "the laser found no pellet at the mouth (" + found.empty_reason + ")";
      return std::nullopt;
    }
    LearnFromJam(found.detections.front());
    mouth_planner->SetScene(scan.cloud);
    const hw::Joints q_now = dev.robot.LatestState().joints;
    std::optional<GraspPlan> plan_on;
    std::string refused;
    for (const perception::Detection& d : found.detections) {
      Result<GraspPlan, GraspRejection> g = mouth_planner->PlanGrasp(d, q_now);
      if (g) {
        plan_on = std::move(*g);
        break;
      }
      refused = g.Error().why;
    }
    if (!plan_on) {
      *why = "no grasp on the stuck pellet: " + refused;
      return std::nullopt;
    }
    const perception::Detection& d = plan_on->detection;
    char seen[200];
    std::snprintf(seen, sizeof seen,
                  "the %s pellet at X %.1f Y %.1f Z %.1f mm, axis %.0f deg from the tube's",
                  std::string(hw::ToString(d.posture)).c_str(), d.centre_Base.x() * 1e3,
                  d.centre_Base.y() * 1e3, d.centre_Base.z() * 1e3,
                  hw::RadToDeg(std::acos(std::min(1.0, std::abs(d.axis_Base.z())))));
    Log(std::string("jam: ") + seen + ", picked from the mouth at " +
        hw::FormatKuka(hw::ToKuka(plan_on->X_BaseTcp_grasp)));
    pellet_on_cup = true;
    const hw::CommandResult r =
        Move(hw::PickCommand{plan_on->X_BaseTcp_grasp, plan_on->approach_m});
    if (r.status == hw::CommandStatus::kRefused) {
      pellet_on_cup = false;
      *why = std::string(seen) + ": the pick was refused: " + r.detail;
      return std::nullopt;
    }
    if (!r.Ok()) return RobotFault("the pick from the tube's mouth", r);
    if (!r.state.vacuum) {
      pellet_on_cup = false;
      *why = std::string(seen) + ": no vacuum after the pick";
      return std::nullopt;
    }
    held_from_mouth = true;
    const Result<DropPlan> drop = planner.PlanDrop(*plan_on, DropAim(*plan_on), r.state.joints);
    if (!drop) {
      return event::Fault{"no drop pose into the tube for the pellet taken out of its mouth: " +
                          drop.Error() + " (the pellet is on the cup)"};
    }
    const hw::CommandResult dr = Move(hw::DropCommand{drop->X_BaseTcp, drop->approach_m});
    if (dr.status == hw::CommandStatus::kFault && dr.vacuum_lost) {
      pellet_on_cup = false;
      held_from_mouth = false;
      ++report.lost_in_transit;
      *lost = true;
      *why = std::string(seen) + ": lost from the cup on the way to the drop: " + dr.detail;
      if (const Result<Done> ack = dev.robot.AcknowledgeFault(); !ack)
        return event::Fault{"the robot's fault after losing a pellet cannot be cleared: " +
                            ack.Error()};
      return std::nullopt;
    }
    if (!dr.Ok()) return RobotFault("the drop of the pellet taken out of the mouth", dr);
    pellet_on_cup = false;
    held_from_mouth = false;
    *why = std::string(seen) + ": taken out and dropped in again";
    return std::nullopt;
  }

  CellEvent Monitor() {
    const hw::CommandResult r = Move(hw::CameraPoseCommand{cfg.robot.X_BaseTcp_camera_home});
    if (!r.Ok()) return RobotFault("to the camera home pose", r);
    home_camera = perception::CameraAt(cfg, r.state.X_BaseTcp);
    hw::Image now = Grab();
    Notify("the boat's image", [&] {
      if (observer.boat_image) observer.boat_image(now);
    });
    const perception::ImageChange change =
        perception::CompareImages(reference, now, options.change);
    reference = std::move(now);
    // The pellet's footprint in the image, and the picked pellet's own change.
    const double depth =
        (home_camera.X_BaseCamera.inverse() * cfg.boat.X_BaseBoat.translation()).z();
    const double r_px = 0.5 * cfg.pellet.diameter_m / home_camera.PixelSizeAt(depth);
    const double footprint_px = M_PI * r_px * r_px;
    int own = 0;
    if (grasp) {
      if (const auto px = home_camera.Project(grasp->detection.centre_Base))
        own = change.CountNear(*px, 1.6 * r_px);
    }
    int dropped = 0;
    for (Hypothesis& h : queue) {
      if (h.done) continue;
      const std::optional<Eigen::Vector2d> px = home_camera.Project(h.detection.centre_Base);
      if (!px || change.CountNear(*px, 1.2 * r_px) > 0.05 * footprint_px) {
        h.done = true;
        ++dropped;
      }
    }
    report.hypotheses_dropped += dropped;
    const double elsewhere = (change.changed_px - own) / footprint_px;
    const bool large = elsewhere > options.large_disturbance_pellets;
    if (large) ++report.large_disturbances;
    if (dropped > 0 || large) {
      char line[160];
      std::snprintf(line, sizeof line,
                    "the image changed beyond the pick (%.1f pellet footprints): %d hypotheses "
                    "dropped%s",
                    elsewhere, dropped, large ? "; rescanning" : "");
      Log(line);
    }
    grasp.reset();
    return event::Disturbed{large};
  }

  CellEvent Perform(CellState s) {
    try {
      switch (s) {
        case CellState::kHome:
          return Home();
        case CellState::kLocateTube:
          return LocateTube();
        case CellState::kScan:
          return Scan();
        case CellState::kPerceive:
          return Perceive();
        case CellState::kSelect:
          return Select();
        case CellState::kPick:
          return Pick();
        case CellState::kPlace:
          return Place();
        case CellState::kMonitor:
          return Monitor();
        case CellState::kCleared:
        case CellState::kStopped:
          break;
      }
    } catch (const std::exception& e) {
      return event::Fault{std::string(ToString(s)) + ": " + e.what()};
    }
    return event::Fault{"no action in state " + std::string(ToString(s))};
  }

  // A run that stops with a pellet on the cup puts it back into the boat where it was picked
  // (the one place known to be free and reachable from above), so that no pellet leaves the boat
  // except into the tube: not when the operator stopped the run, nor when the robot cannot take
  // a command (a fault, the link lost). Says what became of the pellet ("" when none was held).
  std::string PutBackHeldPellet() {
    const hw::RobotState s = dev.robot.LatestState();
    if (held_from_mouth && pellet_on_cup && s.vacuum) {
      return "a pellet is still on the cup, taken out of the tube's mouth; take it off by hand";
    }
    if (!grasp || !pellet_on_cup) return "";
    if (last_move.status == hw::CommandStatus::kDisconnected) {
      // The last state the PC has is from before the link went: it may not show the seal.
      return s.vacuum ? "a pellet is still on the cup: the link to the robot is lost; take it "
                        "off by hand"
                      : "the link to the robot is lost with a pick under way: a pellet may be on "
                        "the cup; look before the program is restarted";
    }
    if (!s.vacuum) return "";
    if (stop_requested) return "a pellet is still on the cup (the run was stopped on request)";
    if (s.fault) {
      return "a pellet is still on the cup: the robot cannot put it back (status " +
             std::to_string(s.status) + "); take it off by hand";
    }
    const std::string failed = ReleaseWherePicked();
    if (!failed.empty()) return "a pellet " + failed;
    if (last_move.vacuum_lost)
      return "the pellet on the cup fell off on the way back into the boat";
    report.held_pellet_put_back = true;
    return "the pellet on the cup was put back into the boat at " +
           hw::FormatKuka(hw::ToKuka(grasp->X_BaseTcp_grasp)) + ", where it was picked";
  }

  // The pellet on the cup released where it was picked (that place is free, and reachable from
  // above), the cup just above its grasp pose. "" when it is off the cup; else what is wrong,
  // as the end of a sentence that begins "a pellet".
  std::string ReleaseWherePicked() {
    hw::Pose X = grasp->X_BaseTcp_grasp;
    X.translation().z() += options.put_back_clearance_m;
    const hw::CommandResult r =
        Move(hw::DropCommand{X, cfg.robot.speeds.approach_m}, &report.motion_s);
    if (r.status == hw::CommandStatus::kFault && r.vacuum_lost) {
      // Off the cup on the way back: where it fell, the next scan finds it (or the tally: lost).
      ++report.lost_in_transit;
      pellet_on_cup = false;
      Log("the pellet going back into the boat fell off the cup on the way: " + r.detail);
      if (const Result<Done> ack = dev.robot.AcknowledgeFault(); !ack) {
        return "fell off the cup and the robot's fault cannot be cleared: " + ack.Error();
      }
      return "";
    }
    if (!r.Ok()) {
      return "is still on the cup: putting it back into the boat failed: " + r.detail +
             "; take it off by hand";
    }
    if (dev.robot.LatestState().vacuum) {
      return "may still be on the cup: the vacuum switch is on after putting it back";
    }
    pellet_on_cup = false;
    return "";
  }

  ClearReport Run() {
    start_s = Now();
    report.fusion = cfg.perception.fusion;
    CellState state = CellState::kHome;
    while (state != CellState::kCleared && state != CellState::kStopped) {
      // A pause takes effect between pellets: the last one placed and the boat imaged. A person
      // may have reached into the cell meanwhile: the boat is imaged again (the monitoring step,
      // against the image from before the pause) before the queue is trusted; before a scan
      // nothing is to be checked.
      if ((state == CellState::kSelect || state == CellState::kScan) && HoldWhilePaused() &&
          !stop_requested && state == CellState::kSelect) {
        Log("resumed: the boat imaged again for what changed during the pause");
        state = CellState::kMonitor;
      }
      TakePendingLines();
      if (stop_requested) {
        report.stop_reason = "stopped on request";
        stopped_on_request = true;
        state = CellState::kStopped;
        break;
      }
      const CellEvent e = Perform(state);
      const CellState next = Next(state, e);
      if (const auto* f = std::get_if<event::Fault>(&e)) {
        stopped_on_request = stop_requested;
        report.stop_reason = stopped_on_request ? "stopped on request (" + f->why + ")" : f->why;
        TakePendingLines();
        Log("stopped in " + std::string(ToString(state)) + ": " + f->why);
        report.held_pellet_at_stop = PutBackHeldPellet();
        if (!report.held_pellet_at_stop.empty()) Log(report.held_pellet_at_stop);
      } else if (next == CellState::kStopped) {
        report.stop_reason = "event '" + Describe(e) + "' in state " +
                             std::string(ToString(state)) + " is not expected";
        Log(report.stop_reason);
      }
      state = next;
      report.total_s = Now() - start_s;
      Notify("the progress line", [&] {
        if (observer.progress) observer.progress(report, state);
      });
    }
    TakePendingLines();
    {
      // Who stopped it: only when the run ended for the request (a stop asked for while a fault
      // was being dealt with is in the log, not the reason).
      std::lock_guard lock(requests_mutex);
      if (stopped_on_request && !stop_from.empty() && state == CellState::kStopped) {
        report.stop_requested_by = stop_from;
        report.stop_reason += " from " + stop_from;
      }
    }
    report.cleared = state == CellState::kCleared;
    report.total_s = Now() - start_s;
    return report;
  }
};

CellController::CellController(const hw::CellConfig& config, CellDevices devices,
                               ClearOptions options, ClearObserver observer)
    : impl_(std::make_unique<Impl>(config, devices, std::move(options), std::move(observer))) {}

CellController::~CellController() = default;

ClearReport CellController::Run() { return impl_->Run(); }

void CellController::RequestStop(const std::string& from) {
  {
    std::lock_guard lock(impl_->requests_mutex);
    if (impl_->stop_from.empty()) {
      impl_->stop_from = from;
      impl_->LogFromElsewhere("stop requested from " + from + ": the robot stops and holds still");
    } else {
      impl_->LogFromElsewhere("stop requested again from " + from + " (already stopping)");
    }
    impl_->stop_requested = true;
  }
  impl_->requests_changed.notify_all();
  impl_->dev.robot.Stop();
}

void CellController::RequestPause(const std::string& from) {
  std::lock_guard lock(impl_->requests_mutex);
  if (impl_->pause_requested) {
    impl_->LogFromElsewhere("pause requested from " + from + " (already asked for by " +
                            impl_->pause_from + ")");
    return;
  }
  impl_->pause_requested = true;
  impl_->pause_from = from;
  impl_->LogFromElsewhere("pause requested from " + from + ": after the current pick");
}

void CellController::Resume(const std::string& from) {
  {
    std::lock_guard lock(impl_->requests_mutex);
    if (!impl_->pause_requested) {
      impl_->LogFromElsewhere("resume requested from " + from + " (not paused)");
      return;
    }
    impl_->pause_requested = false;
    impl_->LogFromElsewhere(std::string(impl_->waiting ? "resumed" : "pause withdrawn") + " from " +
                            from);
  }
  impl_->requests_changed.notify_all();
}

bool CellController::PauseRequested() const {
  std::lock_guard lock(impl_->requests_mutex);
  return impl_->pause_requested;
}

bool CellController::Waiting() const { return impl_->waiting; }

}  // namespace binpick::control

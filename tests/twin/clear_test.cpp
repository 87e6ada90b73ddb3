// Clearing boats on the twin: binpick clear end to end, and the cell controller against the faults
// a cell has (a cup that does not seal, a pellet dropped on the way, a pellet knocked by a pick, a
// tube that is not where it should be, a camera that stops answering). The twin's ground truth
// says where every pellet ended.
#include <algorithm>
#include <atomic>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <binpick/control/cell_controller.hpp>
#include <binpick/control/cli.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/kuka_robot.hpp>
#include <binpick/twin/controller_arm.hpp>
#include <binpick/twin/virtual_controller.hpp>

#include "clear_output.hpp"
#include "test_config.hpp"
#include "twin_cell.hpp"
#include "ui_bridge.hpp"
#include "ui_hub.hpp"

namespace binpick::control {
namespace {

using binpick::test::Config;
using namespace std::chrono_literals;

std::filesystem::path TempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("binpick_clear_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  return dir;
}

struct Outcome {
  int collector = 0;
  int boat = 0;
  int lost = 0;
  int mouth = 0;  // on the tube's mouth or jammed in it
  int fixed_collisions = 0;
};

Outcome Where(internal::TwinCell& cell) {
  cell.Finish(0.5);  // the last pellet down the tube
  Outcome o;
  for (const twin::PelletTruth& t : cell.world.Truth()) {
    o.collector += t.location == twin::PelletLocation::kCollector;
    o.boat +=
        t.location == twin::PelletLocation::kBoat || t.location == twin::PelletLocation::kHeld;
    o.lost += t.location == twin::PelletLocation::kLost;
    o.mouth += t.location == twin::PelletLocation::kMouth;
  }
  for (const twin::Collision& c : cell.Collisions())
    o.fixed_collisions += c.other_geom.rfind("pellet_", 0) != 0;
  return o;
}

std::unique_ptr<internal::TwinCell> MakeCell(
    int pellets, std::uint64_t seed, int layers, std::optional<Eigen::Vector2d> tube_offset = {},
    internal::TwinRobot robot = internal::TwinRobot::kSimulated) {
  internal::TwinCellOptions o;
  o.robot = robot;
  o.pile.pellets = pellets;
  o.pile.seed = seed;
  o.pile.layers = layers;
  o.tube_offset_m = tube_offset;
  std::ostringstream quiet;
  return internal::TwinCell::Make(Config(), o, quiet);
}

// ---- binpick clear, as the README runs it ------------------------------------------------------

TEST(ClearCommand, ClearsASeeded20PelletBoatWithNothingLostAndNoCollision) {
  const auto out = TempDir("cli");
  std::ostringstream stdout_text;
  std::ostringstream stderr_text;
  const int code =
      RunCli({"clear", "--pellets", "20", "--seed", "1", "--layers", "2", "--report", out.string()},
             stdout_text, stderr_text);
  ASSERT_EQ(code, kExitOk) << stdout_text.str() << stderr_text.str();
  EXPECT_NE(stderr_text.str().find("pellets left 0 | placed 20"), std::string::npos)
      << stderr_text.str();  // the progress line
  std::ifstream in(out / "report.json");
  const nlohmann::json r = nlohmann::json::parse(in);
  EXPECT_TRUE(r["cleared"].get<bool>());
  EXPECT_EQ(r["pellets_initial"].get<int>(), 20);
  EXPECT_EQ(r["pellets_in_collector"].get<int>(), 20);
  EXPECT_EQ(r["pellets_left"].get<int>(), 0);
  EXPECT_EQ(r["pellets_lost"].get<int>(), 0);
  EXPECT_EQ(r["collisions"].get<int>(), 0);
  EXPECT_GE(r["attempts"].get<int>(), 20);
  EXPECT_EQ(r["picks"].get<int>(), 20);
  EXPECT_GE(r["scans"].get<int>(), 2);  // the last one shows the boat empty
  EXPECT_LT(r["tube_localisation_error_mm"].get<double>(), 0.2);
  const double sim = r["sim_time_s"].get<double>();
  const auto& t = r["time_s"];
  EXPECT_NEAR(t["scan"].get<double>() + t["motion"].get<double>(), sim, 0.05 * sim);
  // scenes/cell.yaml leaves fusion off: nothing was weighed against the image.
  EXPECT_FALSE(r["fusion"]["on"].get<bool>());
  EXPECT_EQ(r["fusion"]["detections"].get<int>(), 0);
  // The tube's last view is kept through the run and written once, at the end, with the rest.
  for (const char* picture :
       {"first_scan_detections.png", "first_image.png", "tube_mouth.png", "tube_last_view.png",
        "last_scan_detections.png", "final_state.png", "final_overview.png"}) {
    EXPECT_TRUE(std::filesystem::exists(out / picture)) << picture;
    EXPECT_NE(std::find(r["pictures"].begin(), r["pictures"].end(), picture), r["pictures"].end())
        << picture;
  }
  EXPECT_FALSE(std::filesystem::exists(out / "tube_change.png"));  // the mouth was always clear
  std::filesystem::remove_all(out);
}

// The default test of the cell as it is at a site: the twin built as built (its arm's kinematic
// errors, its sensors' mounts, lens and clock; scenes/cell-as-built.yaml), the controller with
// only what calibration made of it (scenes/cell-as-built.calibrated.yaml, by ci/calibrate-twin).
TEST(ClearCommand, ClearsABoatOnTheCalibratedAsBuiltTwin) {
  const auto out = TempDir("as_built");
  std::ostringstream stdout_text;
  std::ostringstream stderr_text;
  const int code = RunCli({"clear", "--config", BINPICK_SCENES_DIR "/cell-as-built.calibrated.yaml",
                           "--twin-truth", BINPICK_SCENES_DIR "/cell-as-built.yaml", "--pellets",
                           "12", "--seed", "7", "--layers", "2", "--report", out.string()},
                          stdout_text, stderr_text);
  ASSERT_EQ(code, kExitOk) << stdout_text.str() << stderr_text.str();
  std::ifstream in(out / "report.json");
  const nlohmann::json r = nlohmann::json::parse(in);
  EXPECT_TRUE(r["cleared"].get<bool>());
  EXPECT_EQ(r["pellets_in_collector"].get<int>(), 12);
  EXPECT_EQ(r["pellets_lost"].get<int>(), 0);
  EXPECT_EQ(r["collisions"].get<int>(), 0);
  EXPECT_EQ(r["jams"].get<int>(), r["jams_recovered"].get<int>());
  // The laser's mouth is not the camera's on an arm as built (the nominal twin: the same).
  EXPECT_GT(r["tube_laser_from_camera_mm"].get<double>(), 0.05);
  std::filesystem::remove_all(out);
}

TEST(ClearCommand, ARunThatFailsLeavesNoneOfItsOutputsAndNoneOfAnEarlierRunsAndSaysSo) {
  const auto out = TempDir("failed");
  std::filesystem::create_directories(out);
  // What an earlier run left, and a file that is not the run's (it stays).
  for (const char* old : {"report.json", "first_image.png", "final_state.png", "notes.txt"})
    std::ofstream(out / old) << "earlier\n";
  // The KUKA twin's program does not load: the run fails after the outputs were set up.
  const std::filesystem::path krl = out / "Broken.src";
  std::ofstream(krl) << "DEF Broken()\n  PTP {A1 0\nEND\n";
  std::ostringstream o;
  std::ostringstream e;
  int code = kExitOk;
  try {
    code = RunCli({"clear", "--pellets", "3", "--seed", "1", "--robot", "kuka-twin", "--krl",
                   krl.string(), "--report", out.string()},
                  o, e);
  } catch (const std::exception& ex) {
    code = -1;  // RunCli reports errors itself; either way the run failed
    e << ex.what();
  }
  EXPECT_NE(code, kExitOk) << o.str() << e.str();
  EXPECT_NE(e.str().find("nothing written to " + out.string()), std::string::npos) << e.str();
  for (const char* gone : {"report.json", "first_image.png", "final_state.png"})
    EXPECT_FALSE(std::filesystem::exists(out / gone)) << gone;
  EXPECT_TRUE(std::filesystem::exists(out / "notes.txt"));
  for (const auto& entry : std::filesystem::directory_iterator(out))
    EXPECT_EQ(entry.path().filename().string().rfind(".binpick-staging", 0), std::string::npos)
        << entry.path();
  std::filesystem::remove_all(out);
}

TEST(ClearCommand, WithFusionOnEveryScansPelletsAreWeighedAgainstTheImageAndTheBoatCleared) {
  const auto out = TempDir("fusion");
  // Switched on by the configuration, as a site would.
  const std::filesystem::path config = binpick::test::WriteConfigWithFusion(out / "fusion.yaml");
  std::ostringstream o;
  std::ostringstream e;
  const int code = RunCli({"clear", "--config", config.string(), "--pellets", "8", "--seed", "3",
                           "--layers", "2", "--report", (out / "report").string()},
                          o, e);
  ASSERT_EQ(code, kExitOk) << o.str() << e.str();
  std::ifstream in(out / "report" / "report.json");
  const nlohmann::json r = nlohmann::json::parse(in);
  EXPECT_EQ(r["pellets_in_collector"].get<int>(), 8);
  EXPECT_EQ(r["pellets_lost"].get<int>(), 0);
  EXPECT_EQ(r["collisions"].get<int>(), 0);
  const nlohmann::json& f = r["fusion"];
  EXPECT_TRUE(f["on"].get<bool>());
  // Every hypothesis of every scan went through fusion; the camera home pose sees the whole
  // boat, and the image found something to weigh in for some of the partly seen pellets.
  EXPECT_EQ(f["detections"].get<int>(), r["hypotheses"].get<int>());
  EXPECT_EQ(f["not_in_image"].get<int>(), 0);
  EXPECT_GT(f["refined_by_circle"].get<int>() + f["refined_by_line"].get<int>(), 0);
  EXPECT_GT(f["mean_shift_mm"].get<double>(), 0.0);
  bool logged = false;
  for (const nlohmann::json& line : r["log"])
    logged = logged || line.get<std::string>().find("; fusion in ") != std::string::npos;
  EXPECT_TRUE(logged);
  std::filesystem::remove_all(out);
}

TEST(ClearCommand, ATubeThatIsNotWhereItShouldBeStopsTheRunBeforeAnyPick) {
  const auto out = TempDir("tube");
  std::ostringstream o;
  std::ostringstream e;
  const int code = RunCli({"clear", "--pellets", "3", "--seed", "2", "--layers", "1",
                           "--tube-offset-mm", "40", "0", "--report", out.string()},
                          o, e);
  EXPECT_EQ(code, kExitFailure);
  EXPECT_NE(e.str().find("stopped: the tube's mouth was not found within 10.0 mm"),
            std::string::npos)
      << e.str();
  std::ifstream in(out / "report.json");
  const nlohmann::json r = nlohmann::json::parse(in);
  EXPECT_EQ(r["attempts"].get<int>(), 0);
  EXPECT_EQ(r["pellets_left"].get<int>(), 3);
  EXPECT_EQ(r["collisions"].get<int>(), 0);
  EXPECT_TRUE(std::filesystem::exists(out / "tube_mouth.png"));
  std::filesystem::remove_all(out);
}

// ---- The KUKA twin: the real driver, krl/'s program on the virtual controller, loopback RSI ----

TEST(ClearCommand, ClearsA5PelletBoatThroughTheKukaDriverAndTheKrlProgram) {
  const auto out = TempDir("kuka");
  std::ostringstream stdout_text;
  std::ostringstream stderr_text;
  const int code = RunCli({"clear", "--pellets", "5", "--seed", "1", "--layers", "1", "--robot",
                           "kuka-twin", "--report", out.string()},
                          stdout_text, stderr_text);
  ASSERT_EQ(code, kExitOk) << stdout_text.str() << stderr_text.str();
  std::ifstream in(out / "report.json");
  const nlohmann::json r = nlohmann::json::parse(in);
  EXPECT_EQ(r["robot"].get<std::string>(), "kuka-twin");
  EXPECT_EQ(r["pellets_in_collector"].get<int>(), 5);
  EXPECT_EQ(r["pellets_lost"].get<int>(), 0);
  EXPECT_EQ(r["collisions"].get<int>(), 0);
  EXPECT_EQ(r["robot_faults"].get<int>(), 0);
  const nlohmann::json& link = r["kuka_link"];
  EXPECT_EQ(link["program"].get<std::string>(), "OrientedPickingWithScan.src");
  // Every <Rob> of the run was answered, none late, none malformed; the program ran until the
  // end of the run stopped it.
  EXPECT_GT(link["frames"].get<int>(), 1000);
  EXPECT_EQ(link["answered"].get<int>(), link["frames"].get<int>());
  EXPECT_EQ(link["late_answers"].get<int>(), 0);
  EXPECT_EQ(link["malformed"].get<int>(), 0);
  EXPECT_EQ(link["program_outcome"].get<std::string>(), "stopped");
  std::filesystem::remove_all(out);
}

TEST(KukaTwinFaults, APelletDroppedOnTheWayStopsTheProgramAtOnceAndIsFoundAgain) {
  auto cell = MakeCell(3, 7, 1, {}, internal::TwinRobot::kKukaTwin);
  // Carried to the tube's view with the first pellet, the vacuum supply fails for 0.3 s: the
  // program's interrupt stops the arm and reports STATUS_VAC_LOST; the pellet falls back into
  // the boat. The observer runs on the controller's thread.
  std::atomic<bool> done{false};
  twin::ControllerArm* arm = cell->ControllerArm();
  ASSERT_NE(arm, nullptr);
  const int handle = cell->Arm().AddCycleObserver([&](const hw::RobotState& s) {
    if (done || !s.vacuum) return;
    if (cell->Robot().LatestState().status != static_cast<int>(hw::kuka::Command::kCameraPose))
      return;
    arm->FailVacuum(0.3);
    done = true;
  });
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  ASSERT_TRUE(done);
  EXPECT_TRUE(r.cleared) << r.stop_reason;
  EXPECT_EQ(r.lost_in_transit, 1);
  EXPECT_GE(r.scans, 3);  // the first, the one that found it again, the empty one
  // Noticed in the command itself, by the program's fault status, not later by the switch.
  bool reported = false;
  for (const std::string& line : r.log)
    reported = reported || (line.find("lost in transit") != std::string::npos &&
                            line.find("status -2") != std::string::npos);
  EXPECT_TRUE(reported);
  const Outcome o = Where(*cell);
  cell->Arm().RemoveCycleObserver(handle);
  EXPECT_EQ(o.collector, 3);
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

// The RSI link goes down while the first pick lifts its pellet, for `cycles` cycles, then comes
// back (the observer runs on the controller's thread).
int CutTheLinkInTheFirstPick(internal::TwinCell& cell, int cycles, std::atomic<bool>* done) {
  twin::VirtualController* vkrc = cell.Controller();
  return cell.Arm().AddCycleObserver([&cell, vkrc, cycles, done](const hw::RobotState& s) {
    if (*done || !s.vacuum) return;
    if (cell.Robot().LatestState().status != static_cast<int>(hw::kuka::Command::kPick)) return;
    vkrc->CutLink(cycles);
    *done = true;
  });
}

TEST(KukaTwinFaults, AnRsiLinkThatDropsBrieflyInAPickComesBackAndTheBoatIsCleared) {
  auto cell = MakeCell(3, 12, 1, {}, internal::TwinRobot::kKukaTwin);
  ASSERT_NE(cell->Controller(), nullptr);
  // 4 cycles (48 ms): within the program's MAX_LATE_PACKAGES (10) and the driver's silence (10
  // cycles, in wall time: a margin for a slow build). TCP delivers the held-back <Rob>s at once
  // when the link is back.
  std::atomic<bool> done{false};
  const int handle = CutTheLinkInTheFirstPick(*cell, 4, &done);
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  ASSERT_TRUE(done);
  EXPECT_TRUE(r.cleared) << r.stop_reason;
  // Both sides saw it: the controller counted the late answers, the driver the gap, and the
  // report's link section says so.
  EXPECT_GE(cell->Controller()->LateAnswers(), 4);
  const hw::KukaLinkStats link = cell->Kuka()->LinkStats();
  EXPECT_GE(link.gaps, 1u);
  EXPECT_GE(link.longest_gap.count(), 4 * 12);
  EXPECT_LT(link.longest_gap.count(), 10 * 12);
  EXPECT_GE(link.skipped, 3u);  // the backlog, answered by its newest document only
  const nlohmann::json j = internal::KukaLinkJson(*cell->Kuka());
  EXPECT_GE(j.at("gaps").get<int>(), 1);
  EXPECT_GE(j.at("longest_gap_ms").get<int>(), 4 * 12);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.collector, 3);
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

TEST(KukaTwinFaults, AnRsiLinkDownPastTheLateLimitStopsTheArmWithThePelletStillOnTheCup) {
  auto cell = MakeCell(3, 12, 1, {}, internal::TwinRobot::kKukaTwin);
  // 40 cycles (480 ms): past MAX_LATE_PACKAGES, the controller stops the program (ERX) and the
  // arm where it is; the driver sees the link lost. When the network is back the program is not
  // running: nothing moves until it is restarted at the pendant.
  std::atomic<bool> done{false};
  const int handle = CutTheLinkInTheFirstPick(*cell, 40, &done);
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  ASSERT_TRUE(done);
  EXPECT_FALSE(r.cleared);
  EXPECT_NE(r.stop_reason.find("pick"), std::string::npos) << r.stop_reason;
  EXPECT_NE(r.stop_reason.find("the link to the controller was lost"), std::string::npos)
      << r.stop_reason;
  EXPECT_EQ(r.pellets_removed, 0);
  // What became of the pellet on the cup is in the report: it cannot be put back without a link.
  EXPECT_FALSE(r.held_pellet_put_back);
  EXPECT_NE(r.held_pellet_at_stop.find("the link to the robot is lost"), std::string::npos)
      << r.held_pellet_at_stop;
  const nlohmann::json j = internal::ControllerReportJson(r);
  EXPECT_EQ(j.at("held_pellet_at_stop").get<std::string>(), r.held_pellet_at_stop);
  // The controller's own word for it, as a KRC2 shows it: its late limit (ERX), or - when the
  // PC's silence limit (ten cycles of wall time; the twin runs lock-step, a slow build slower
  // than real time) closed the link first - the link closed by the PC. Both stop the program.
  // (The PC may notice the silence a cycle before the controller's limit: give it a moment.)
  std::string ended;
  for (int k = 0; k < 200 && (ended = cell->ControllerOutcome()).empty(); ++k)
    std::this_thread::sleep_for(10ms);
  const hw::Joints q_stopped = cell->world.ArmJoints();
  EXPECT_TRUE(ended.find("ERX: Defined timeout limit was reached") != std::string::npos ||
              ended.find("the PC closed the RSI connection") != std::string::npos)
      << ended;
  const Outcome o = Where(*cell);
  // The arm held still (half a second later, where it stopped) and nothing left the boat.
  EXPECT_LT((cell->world.ArmJoints() - q_stopped).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(o.boat, 3);  // two in it, one on the cup above it
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
  // The link back, the controller is not: a command is refused with the reason.
  const hw::CommandResult again = cell->Robot().Execute(hw::HomeCommand{}, 2s);
  EXPECT_EQ(again.status, hw::CommandStatus::kDisconnected) << again.detail;
}

TEST(KukaTwinFaults, ATouchOfTheBoatWallStopsTheArmAndTheProgram) {
  auto cell = MakeCell(1, 1, 1, {}, internal::TwinRobot::kKukaTwin);
  // A grasp 4 mm below the top of the boat's +y wall: the cup comes down on the wall.
  const hw::BoatConfig& boat = Config().boat;
  hw::Pose grasp = hw::FromKuka({0, 0, 0, 180, 0, 180});
  grasp.translation() =
      boat.X_BaseBoat * Eigen::Vector3d(0.0, boat.interior_width_m / 2 + boat.wall_thickness_m / 2,
                                        boat.wall_height_m - 0.004);
  const hw::CommandResult r = cell->Robot().Execute(hw::PickCommand{grasp, 0.05}, 30s);
  EXPECT_NE(r.status, hw::CommandStatus::kDone) << r.detail;
  EXPECT_NE(cell->ControllerOutcome().find("collision detection"), std::string::npos)
      << cell->ControllerOutcome();
  const std::vector<twin::Collision> collisions = cell->Collisions();
  ASSERT_FALSE(collisions.empty());
  EXPECT_TRUE(twin::TouchesFixedCell(collisions.front())) << twin::Describe(collisions.front());
  EXPECT_NE(collisions.front().other_geom.find("boat"), std::string::npos)
      << collisions.front().other_geom;
  // The arm stopped at the touch: not pressed on into the wall.
  EXPECT_LT(collisions.front().penetration_m, 0.002);
}

// ---- Faults, against the controller directly ---------------------------------------------------

// ---- The operator's controls: pause, resume and stop from another thread ------------------------

TEST(ClearControls, APauseHoldsTheArmStillBetweenPelletsUntilResumedAndTheBoatIsCleared) {
  auto cell = MakeCell(4, 5, 1);
  std::atomic<bool> asked{false};
  ClearObserver observer;
  CellController* self = nullptr;
  observer.progress = [&](const ClearReport& r, CellState) {
    if (r.pellets_removed == 1 && !asked.exchange(true)) self->RequestPause("the test's page");
  };
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()}, {},
                            observer);
  self = &controller;
  std::atomic<bool> held_still{false};
  std::thread page([&] {
    const auto give_up = std::chrono::steady_clock::now() + 120s;
    while (!controller.Waiting() && std::chrono::steady_clock::now() < give_up)
      std::this_thread::sleep_for(5ms);
    EXPECT_TRUE(controller.Waiting()) << "the pause never took effect";
    const hw::RobotState a = cell->Robot().LatestState();
    std::this_thread::sleep_for(400ms);
    const hw::RobotState b = cell->Robot().LatestState();
    // Meanwhile a person moves a pellet in the boat by hand: 30 mm along the boat, lying.
    {
      std::lock_guard lock(cell->world.Mutex());
      for (const twin::PelletTruth& t : cell->world.Truth()) {
        if (t.location != twin::PelletLocation::kBoat) continue;
        hw::Pose X = t.X_BasePellet;
        X.translation().x() +=
            X.translation().x() > Config().boat.X_BaseBoat.translation().x() ? -0.03 : 0.03;
        cell->world.PlacePellet(t.id, X);
        break;
      }
    }
    held_still = (a.joints - b.joints).cwiseAbs().maxCoeff() == 0.0 && a.stamp == b.stamp;
    EXPECT_TRUE(controller.PauseRequested());
    controller.Resume("the test's page");
  });
  const ClearReport r = controller.Run();
  page.join();
  EXPECT_TRUE(held_still) << "the arm moved (or the clock ran) while paused";
  EXPECT_TRUE(r.cleared) << r.stop_reason;
  EXPECT_EQ(r.pauses, 1);
  EXPECT_EQ(r.pellets_removed, 4);
  const auto has = [&](const std::string& text) {
    for (const std::string& line : r.log)
      if (line.find(text) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(has("pause requested from the test's page: after the current pick"));
  EXPECT_TRUE(has("paused: the arm holds still at"));
  EXPECT_TRUE(has("resumed from the test's page"));
  // The boat imaged again after the pause: the pellet moved by hand is seen gone from where it
  // was detected, and is not picked there.
  EXPECT_TRUE(has("resumed: the boat imaged again for what changed during the pause"));
  EXPECT_TRUE(has("the image changed beyond the pick")) << "the move during the pause went unseen";
  EXPECT_GE(r.hypotheses_dropped, 1);
  EXPECT_EQ(Where(*cell).collector, 4);
}

TEST(ClearControls, AStopFromAnotherThreadCutsThePickUnderWayShortAndTheReportSaysWho) {
  auto cell = MakeCell(5, 6, 1);
  ClearObserver observer;
  std::atomic<bool> second_pick{false};
  observer.progress = [&](const ClearReport& r, CellState s) {
    if (r.pellets_removed == 1 && s == CellState::kPick) second_pick = true;
  };
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()}, {},
                            observer);
  // The page's thread: once the arm is 40 cycles into the second pick, the stop.
  std::atomic<int> cycles{0};
  const int handle = cell->Arm().AddCycleObserver([&](const hw::RobotState&) {
    if (second_pick) ++cycles;
  });
  std::thread page([&] {
    const auto give_up = std::chrono::steady_clock::now() + 120s;
    while (cycles < 40 && std::chrono::steady_clock::now() < give_up)
      std::this_thread::sleep_for(1ms);
    controller.RequestStop("the web page at 127.0.0.1:4711");
  });
  const ClearReport r = controller.Run();
  page.join();
  cell->Arm().RemoveCycleObserver(handle);
  EXPECT_FALSE(r.cleared);
  EXPECT_EQ(r.stop_requested_by, "the web page at 127.0.0.1:4711");
  // The pick under way was cut short: its command ended stopped, the arm holding still.
  EXPECT_EQ(r.stop_reason.rfind("stopped on request (pick: robot stopped", 0), 0u) << r.stop_reason;
  EXPECT_NE(r.stop_reason.find(") from the web page at 127.0.0.1:4711"), std::string::npos)
      << r.stop_reason;
  bool logged = false;
  for (const std::string& line : r.log)
    logged |= line.find("stop requested from the web page at 127.0.0.1:4711") != std::string::npos;
  EXPECT_TRUE(logged);
  EXPECT_EQ(r.pellets_removed, 1);
  EXPECT_EQ(r.picks, 1);
  // Holding still: no command runs, the state no longer changes.
  const hw::RobotState a = cell->Robot().LatestState();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(a.stamp, cell->Robot().LatestState().stamp);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.lost, 0);
  // The one placed went down the tube, or stuck in its mouth: the view before the next drop, which
  // the stop came before, would have found it there.
  EXPECT_EQ(o.collector + o.mouth, 1);
}

TEST(ClearControls, ThePagesRecordsOfAClearingArriveWholeWhileAClientTakesThem) {
  // The bridge on the controller's observer, the hub read by a client thread as the server's
  // would: every topic arrives, each message whole, and the last state is the report's.
  auto cell = MakeCell(3, 8, 1);
  internal::UiHub hub;
  internal::UiBridge bridge(hub, Config(), {});
  bridge.FollowRobot(&cell->Robot());
  std::atomic<bool> done{false};
  std::map<std::string, nlohmann::json> last;
  std::map<std::string, int> count;
  int clouds = 0;
  std::uint32_t cloud_points = 0;
  std::thread client([&] {
    const internal::UiHub::ClientId id = hub.Join({});
    internal::UiFrame f;
    for (;;) {
      const bool finishing = done.load();
      while (hub.Take(id, &f)) {
        if (f.binary) {
          ++clouds;
          ASSERT_EQ(f.data->substr(0, 4), "BPC1");
          std::memcpy(&cloud_points, f.data->data() + 4, 4);
          EXPECT_EQ(f.data->size(), 8 + 12 * static_cast<std::size_t>(cloud_points));
          continue;
        }
        const nlohmann::json m = nlohmann::json::parse(*f.data);  // whole, or this throws
        last[m["topic"]] = m["data"];
        ++count[m["topic"]];
      }
      if (finishing) break;
      std::this_thread::sleep_for(2ms);
    }
    hub.Leave(id);
  });
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()}, {},
                            bridge.Wrap({}, [] { return 0; }));
  bridge.Controller(&controller);
  const ClearReport r = controller.Run();
  bridge.Controller(nullptr);
  bridge.FollowRobot(nullptr);
  bridge.Finished(r, nlohmann::json{{"cleared", r.cleared}, {"pictures", {"a.png"}}});
  bridge.Flush(5s);
  done = true;
  client.join();
  ASSERT_TRUE(r.cleared) << r.stop_reason;
  for (const char* topic :
       {"cell", "robot", "scan", "detections", "grasp", "camera", "tube", "state", "log", "report"})
    EXPECT_TRUE(last.count(topic)) << topic << " never came";
  EXPECT_GE(clouds, 1);
  EXPECT_GT(cloud_points, 1000u);
  EXPECT_LE(cloud_points, 40000u);
  const nlohmann::json& st = last["state"];
  EXPECT_EQ(st["state"], "Cleared");
  EXPECT_EQ(st["finished"], true);
  EXPECT_EQ(st["counters"]["placed"], r.pellets_removed);
  EXPECT_EQ(st["counters"]["attempts"], r.attempts);
  EXPECT_EQ(st["counters"]["scans"], r.scans);
  EXPECT_EQ(st["cycle_times_s"].size(), static_cast<std::size_t>(r.pellets_removed));
  EXPECT_NEAR(st["cycle_s_mean"].get<double>(), r.total_s / r.pellets_removed, 1e-9);
  EXPECT_EQ(last["log"]["lines"].size(), r.log.size());
  EXPECT_EQ(last["report"]["pictures"][0], "a.png");
  EXPECT_TRUE(last["tube"]["mouth"]["found"].get<bool>());
  EXPECT_GT(last["camera"]["png_base64"].get<std::string>().size(), 1000u);
  EXPECT_EQ(last["robot"]["frames_mm"].size(),
            8u);  // the base, the 6 axes' (the flange last), the TCP
  EXPECT_GE(count["robot"], 10);
}

TEST(ClearFaults, ACupThatDoesNotSealMovesOnAndTriesAgain) {
  auto cell = MakeCell(4, 3, 1);
  // The first two picks: the vacuum is cut every cycle of the command (a leaking cup).
  int picks_to_spoil = 2;
  bool spoiling = false;
  const int handle = cell->Arm().AddCycleObserver([&](const hw::RobotState&) {
    if (spoiling) cell->world.SetSuction(false);
  });
  struct SpoilingRobot final : hw::Robot {
    hw::Robot& inner;
    std::function<void(bool)> spoil;
    int* left;
    SpoilingRobot(hw::Robot& r, std::function<void(bool)> s, int* n)
        : hw::Robot("spoiling"), inner(r), spoil(std::move(s)), left(n) {}
    hw::CommandResult Execute(const hw::RobotCommand& c, std::chrono::milliseconds t) override {
      const bool spoil_this = std::holds_alternative<hw::PickCommand>(c) && (*left)-- > 0;
      spoil(spoil_this);
      hw::CommandResult r = inner.Execute(c, t);
      spoil(false);
      return r;
    }
    void Stop() override { inner.Stop(); }
    Result<Done> AcknowledgeFault() override { return inner.AcknowledgeFault(); }
    hw::RobotState LatestState() const override { return inner.LatestState(); }
    hw::PoseHistory PosesBetween(hw::Timestamp b, hw::Timestamp e) const override {
      return inner.PosesBetween(b, e);
    }
    const hw::Kr5Kinematics& Kinematics() const override { return inner.Kinematics(); }
    void OnConfigure() override {}
    void OnActivate() override {}
    void OnDeactivate() override {}
    void OnCleanup() override {}
  } robot(
      cell->Robot(), [&](bool on) { spoiling = on; }, &picks_to_spoil);
  robot.Configure();
  robot.Activate();
  CellController controller(Config(), {robot, cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  EXPECT_TRUE(r.cleared) << r.stop_reason;
  EXPECT_EQ(r.seal_failures, 2);
  EXPECT_EQ(r.attempts, r.picks + 2);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.collector, 4);
  EXPECT_EQ(o.fixed_collisions, 0);
}

TEST(ClearFaults, APelletDroppedOnTheWayIsNoticedAtOnceAndFoundAgainByARescan) {
  auto cell = MakeCell(3, 7, 1);
  // On the way to the tube with the first pellet, as it leaves above the boat, the vacuum fails
  // once: the pellet falls back into the boat.
  int cycles_carrying = 0;
  bool done = false;
  const int handle = cell->Arm().AddCycleObserver([&](const hw::RobotState& s) {
    if (done || !s.vacuum || s.status != static_cast<int>(hw::kuka::Command::kCameraPose)) {
      cycles_carrying = 0;
      return;
    }
    if (++cycles_carrying == 1) {
      cell->world.SetSuction(false);
      done = true;
    }
  });
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  ASSERT_TRUE(done);
  EXPECT_TRUE(r.cleared) << r.stop_reason;
  EXPECT_EQ(r.lost_in_transit, 1);
  EXPECT_GE(r.scans, 3);  // the first, the one that found it again, the empty one
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.collector, 3);
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

TEST(ClearFaults, APelletKnockedByAPickIsSeenInTheImageAndNotPickedWhereItWas) {
  auto cell = MakeCell(12, 5, 1);
  // As the first pick's retreat starts, every other pellet is knocked sideways.
  bool knocked = false;
  const int handle = cell->Arm().AddCycleObserver([&](const hw::RobotState& s) {
    if (knocked || !s.vacuum || s.status != static_cast<int>(hw::kuka::Command::kPick)) return;
    for (int i = 0; i < cell->world.PelletCount(); ++i)
      if (i != cell->world.HeldPellet())
        cell->world.PushPellet(i, Eigen::Vector3d(0.08 * ((i % 2) ? 1 : -1), 0.05, 0.0));
    knocked = true;
  });
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  ASSERT_TRUE(knocked);
  EXPECT_TRUE(r.cleared) << r.stop_reason;
  EXPECT_GE(r.large_disturbances, 1);  // much changed: rescanned rather than picking stale poses
  EXPECT_GE(r.hypotheses_dropped, 1);
  EXPECT_EQ(r.seal_failures, 0);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.collector, 12);
  EXPECT_EQ(o.fixed_collisions, 0);
}

// A pellet lying across the tube's mouth, its ends on the rim (it is longer than the bore is wide):
// it covers the bore.
hw::Pose AcrossTheMouth(const internal::TwinCell& cell) {
  const hw::TubeConfig& tube = cell.world_config.tube;
  const double r = cell.world_config.pellet.diameter_m / 2;
  // Axis along the tube's x, resting on the rim.
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  return tube.X_BaseTube * hw::MakePose(Eigen::Vector3d(0, 0, r + 0.0002), R);
}

// While the second pick lifts its pellet, another pellet of the boat is put across the mouth (as
// if the first had bounced back onto it); `blocker` says which. Returns the observer's handle.
int BlockTheMouthAtTheSecondLift(internal::TwinCell& cell, int* blocker) {
  auto picks_seen = std::make_shared<int>(0);
  auto lifted = std::make_shared<bool>(false);
  return cell.Arm().AddCycleObserver([&cell, blocker, picks_seen, lifted](const hw::RobotState& s) {
    const bool lifting = s.vacuum && s.status == static_cast<int>(hw::kuka::Command::kPick);
    if (lifting && !*lifted && ++*picks_seen == 2 && *blocker < 0) {
      for (int i = 0; i < cell.world.PelletCount() && *blocker < 0; ++i)
        if (i != cell.world.HeldPellet() && cell.world.Location(i) == twin::PelletLocation::kBoat)
          *blocker = i;
      cell.world.PlacePellet(*blocker, AcrossTheMouth(cell));
    }
    *lifted = lifting;
  });
}

TEST(ClearFaults, ATubeMouthBlockedFromTheStartStopsBeforeAnyPick) {
  auto cell = MakeCell(4, 3, 1);
  cell->world.PlacePellet(0, AcrossTheMouth(*cell));
  cell->world.Step(2.0);                                             // it comes to rest there
  ASSERT_EQ(cell->world.Location(0), twin::PelletLocation::kMouth);  // on it, not in the bore
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  EXPECT_FALSE(r.cleared);
  // Covered, the bore is not found or its rim not whole: either way the reason names the mouth
  // and what to look for.
  EXPECT_NE(r.stop_reason.find("the tube's mouth"), std::string::npos) << r.stop_reason;
  EXPECT_TRUE(r.stop_reason.find("not clear") != std::string::npos ||
              r.stop_reason.find("nothing lies on the mouth") != std::string::npos)
      << r.stop_reason;
  EXPECT_EQ(r.attempts, 0);
  EXPECT_TRUE(r.held_pellet_at_stop.empty()) << r.held_pellet_at_stop;
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.boat, 3);  // the other three where they were
  EXPECT_EQ(o.collector, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

TEST(ClearFaults, ATubeMouthBlockedDuringTheRunIsClearedWithTheHeldPelletPutBackFirst) {
  auto cell = MakeCell(5, 8, 1);
  // While the second pick lifts its pellet, another pellet of the boat lands across the mouth
  // (as if the first had bounced back onto it): the check at the tube's view, with the second
  // pellet on the cup, finds the mouth not clear. The pellet on the cup is not dropped onto it: it
  // goes back into the boat where it was picked, the one across the mouth is taken off it and
  // inserted, and the clearing goes on.
  int blocker = -1;
  const int handle = BlockTheMouthAtTheSecondLift(*cell, &blocker);
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  ASSERT_GE(blocker, 0);
  EXPECT_TRUE(r.cleared) << r.stop_reason;
  EXPECT_EQ(r.jams, 1);
  EXPECT_EQ(r.jams_recovered, 1);
  bool put_back = false;
  for (const std::string& line : r.log)
    put_back |= line.find("it goes back into the boat first") != std::string::npos;
  EXPECT_TRUE(put_back);
  EXPECT_FALSE(cell->Robot().LatestState().fault);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.collector, 5);
  EXPECT_EQ(o.boat, 0);
  EXPECT_EQ(o.mouth, 0);
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

TEST(ClearFaults, WithoutJamTriesABlockedMouthStopsTheRunAndPutsTheHeldPelletBack) {
  auto cell = MakeCell(5, 8, 1);
  // While the second pick lifts its pellet, another pellet of the boat lands across the mouth
  // (as if the first had bounced back onto it): the check at the tube's view, with the second
  // pellet on the cup, finds the mouth not clear.
  int blocker = -1;
  const int handle = BlockTheMouthAtTheSecondLift(*cell, &blocker);
  ClearOptions no_tries;
  no_tries.max_jam_tries = 0;  // a cell told not to clear jams itself
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()}, no_tries);
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  ASSERT_GE(blocker, 0);
  EXPECT_FALSE(r.cleared);
  EXPECT_NE(r.stop_reason.find("the tube's mouth"), std::string::npos) << r.stop_reason;
  EXPECT_NE(r.stop_reason.find("after the last drop"), std::string::npos) << r.stop_reason;
  EXPECT_EQ(r.pellets_removed, 1);
  EXPECT_EQ(r.placements_confirmed, 0);  // the first drop's mouth is seen blocked
  EXPECT_EQ(r.jams, 0);
  // The pellet on the cup is not dropped onto the blocked mouth: it goes back into the boat.
  EXPECT_TRUE(r.held_pellet_put_back) << r.held_pellet_at_stop;
  const nlohmann::json j = internal::ControllerReportJson(r);
  EXPECT_TRUE(j.at("held_pellet_put_back").get<bool>());
  EXPECT_NE(j.at("held_pellet_at_stop").get<std::string>().find("put back into the boat"),
            std::string::npos);
  EXPECT_FALSE(cell->Robot().LatestState().fault);
  const Outcome o = Where(*cell);
  EXPECT_EQ(cell->world.Location(blocker), twin::PelletLocation::kMouth);  // still on it
  EXPECT_EQ(o.collector, 1);
  EXPECT_EQ(o.boat, 3);   // the two never picked and the one put back
  EXPECT_EQ(o.mouth, 1);  // the one the test put there
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

TEST(ClearFaults, APelletThatSlipsInTheCupJamsAtTheMouthAndIsTakenOutAndInsertedAgain) {
  auto cell = MakeCell(3, 5, 1);
  // On the way to the tube with the first pellet, it slips 3 mm across the cup's face and the
  // cup keeps its seal: nothing on the cell can see it (the camera does not see the cup). Dropped
  // off the axis, the real tube catches it on its mouth (0.5 mm of clearance). The view of the
  // mouth right after the drop finds it not clear: the laser over the mouth finds the stuck
  // pellet, the cup takes it out and drops it in again, coaxial with the mouth.
  bool slipped = false;
  const int handle = cell->Arm().AddCycleObserver([&](const hw::RobotState& s) {
    if (slipped || !s.vacuum || s.status != static_cast<int>(hw::kuka::Command::kCameraPose))
      return;
    const int held = cell->world.HeldPellet();
    if (held < 0) return;
    // Across the pellet's axis (a slip along it would not move the axis off the tube's).
    const Eigen::Vector3d axis_Tcp =
        cell->world.TcpPose().linear().transpose() * cell->world.PelletPose(held).linear().col(2);
    Eigen::Vector2d across(-axis_Tcp.y(), axis_Tcp.x());
    if (across.norm() < 0.3) across = Eigen::Vector2d::UnitX();  // standing: any way is across
    cell->world.SlipHeldPellet(0.003 * across.normalized());
    slipped = true;
  });
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  ASSERT_TRUE(slipped);
  EXPECT_TRUE(r.cleared) << r.stop_reason;
  // The slipped one's jam at least (a slanted pellet held by its side may jam too: see the note
  // of issue 20), every one cleared.
  EXPECT_GE(r.jams, 1);
  EXPECT_EQ(r.jams_recovered, r.jams);
  EXPECT_EQ(r.jams_unrecovered, 0);
  EXPECT_GE(r.jam_tries, r.jams);
  EXPECT_LE(r.jam_tries, r.jams * ClearOptions{}.max_jam_tries);
  ASSERT_EQ(r.jam_outcomes.size(), static_cast<std::size_t>(r.jams));
  for (const std::string& outcome : r.jam_outcomes)
    EXPECT_NE(outcome.find("cleared after"), std::string::npos) << outcome;
  const nlohmann::json j = internal::ControllerReportJson(r);
  EXPECT_EQ(j.at("jams").get<int>(), r.jams);
  EXPECT_EQ(j.at("jams_recovered").get<int>(), r.jams);
  EXPECT_EQ(r.placements_confirmed, 3);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.collector, 3);
  EXPECT_EQ(o.mouth, 0);
  EXPECT_EQ(o.boat, 0);
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

TEST(ClearFaults, AJamThatComesBackAfterEveryTryStopsTheRunAfterTheTries) {
  auto cell = MakeCell(8, 5, 1);
  // From the first drop on, whenever the empty cup is at a camera pose and nothing lies on the
  // mouth, the test puts a pellet of the boat across it: every try to clear the jam ends with the
  // mouth not clear again, and after the tries the run stops, saying so.
  bool dropped = false;
  int placed = 0;
  const int handle = cell->Arm().AddCycleObserver([&](const hw::RobotState& s) {
    dropped |= s.status == static_cast<int>(hw::kuka::Command::kDrop);
    if (!dropped || s.vacuum || cell->world.HeldPellet() >= 0 ||
        s.status != static_cast<int>(hw::kuka::Command::kCameraPose))
      return;
    int on_mouth = 0;
    int free_one = -1;
    for (int i = 0; i < cell->world.PelletCount(); ++i) {
      const twin::PelletLocation at = cell->world.Location(i);
      on_mouth += at == twin::PelletLocation::kMouth;
      if (at == twin::PelletLocation::kBoat && free_one < 0) free_one = i;
    }
    if (on_mouth > 0 || free_one < 0) return;
    cell->world.PlacePellet(free_one, AcrossTheMouth(*cell));
    ++placed;
  });
  CellController controller(Config(), {cell->Robot(), cell->Camera(), cell->Scanner()});
  const ClearReport r = controller.Run();
  cell->Arm().RemoveCycleObserver(handle);
  EXPECT_FALSE(r.cleared);
  EXPECT_NE(r.stop_reason.find("stuck in the tube's mouth"), std::string::npos) << r.stop_reason;
  EXPECT_NE(r.stop_reason.find("take it out by hand"), std::string::npos) << r.stop_reason;
  EXPECT_EQ(r.jams, 1);
  EXPECT_EQ(r.jams_recovered, 0);
  EXPECT_EQ(r.jams_unrecovered, 1);
  EXPECT_EQ(r.jam_tries, ClearOptions{}.max_jam_tries);
  EXPECT_EQ(placed, ClearOptions{}.max_jam_tries + 1);  // the first, then one after every try
  EXPECT_EQ(r.pellets_removed, 1);                      // nothing else dropped onto it
  EXPECT_FALSE(cell->Robot().LatestState().fault);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.mouth, 1);  // the last one the test put there
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

// A camera that answers a few frames and then no more.
struct FailingCamera final : hw::Camera {
  hw::Camera& inner;
  int frames_left;
  FailingCamera(hw::Camera& c, int n) : hw::Camera("failing camera"), inner(c), frames_left(n) {}
  hw::Image Grab(std::chrono::milliseconds timeout) override {
    if (frames_left-- <= 0) {
      throw TimeoutError("camera: no frame within " + std::to_string(timeout.count()) + " ms");
    }
    return inner.Grab(timeout);
  }
  void SetExposure(std::chrono::microseconds e) override { inner.SetExposure(e); }
  void SetGain(double g) override { inner.SetGain(g); }
  hw::CameraInfo Info() const override { return inner.Info(); }
  void OnConfigure() override {}
  void OnActivate() override {}
  void OnDeactivate() override {}
  void OnCleanup() override {}
};

TEST(ClearFaults, ACameraThatStopsAnsweringStopsTheRunWithTheReasonAndTheArmStill) {
  auto cell = MakeCell(6, 6, 1);
  FailingCamera camera(cell->Camera(), 3);  // the tube, the boat, one placement
  camera.Configure();
  camera.Activate();
  CellController controller(Config(), {cell->Robot(), camera, cell->Scanner()});
  const ClearReport r = controller.Run();
  EXPECT_FALSE(r.cleared);
  EXPECT_NE(r.stop_reason.find("no frame within"), std::string::npos) << r.stop_reason;
  EXPECT_FALSE(cell->Robot().LatestState().fault);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.lost, 0);  // what it had on the cup is still there or placed
  EXPECT_EQ(o.fixed_collisions, 0);
}

TEST(ClearFaults, ACameraThatTimesOutAtTheTubesViewStopsBeforeAnyPelletMoves) {
  auto cell = MakeCell(4, 3, 1);
  FailingCamera camera(cell->Camera(), 0);  // the first frame is the tube's
  camera.Configure();
  camera.Activate();
  CellController controller(Config(), {cell->Robot(), camera, cell->Scanner()});
  const ClearReport r = controller.Run();
  EXPECT_FALSE(r.cleared);
  EXPECT_NE(r.stop_reason.find("no frame within"), std::string::npos) << r.stop_reason;
  EXPECT_EQ(r.picks, 0);
  EXPECT_FALSE(cell->Robot().LatestState().fault);
  // What report.json carries says so.
  const nlohmann::json j = internal::ControllerReportJson(r);
  EXPECT_NE(j.dump().find("no frame within"), std::string::npos);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.boat, 4);  // every pellet where it was: none left the boat
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

// A scanner that delivers `left` profiles and then no more (its stream stops mid-sweep).
struct StoppingScanner final : hw::ProfileScanner {
  hw::ProfileScanner& inner;
  std::size_t left;
  StoppingScanner(hw::ProfileScanner& s, std::size_t n)
      : hw::ProfileScanner("stopping scanner"), inner(s), left(n) {}
  void StartAcquisition() override { inner.StartAcquisition(); }
  std::vector<hw::Profile> Read(std::size_t most, std::chrono::milliseconds timeout) override {
    std::vector<hw::Profile> got = inner.Read(std::min(most, left), timeout);
    left -= std::min(left, got.size());
    if (left == 0) inner.Read(100000, std::chrono::milliseconds(0));  // what comes is dropped
    return got;
  }
  void StopAcquisition() override { inner.StopAcquisition(); }
  hw::ScannerInfo Info() const override { return inner.Info(); }
  hw::AcquisitionStats Stats() const override { return inner.Stats(); }
  void OnConfigure() override {}
  void OnActivate() override {}
  void OnDeactivate() override {}
  void OnCleanup() override {}
};

TEST(ClearFaults, AScannerThatStopsStreamingMidSweepStopsTheRunNamingTheLane) {
  auto cell = MakeCell(6, 4, 1);
  StoppingScanner scanner(cell->Scanner(), 300);  // part of the first lane's
  scanner.Configure();
  scanner.Activate();
  CellController controller(Config(), {cell->Robot(), cell->Camera(), scanner});
  const ClearReport r = controller.Run();
  EXPECT_FALSE(r.cleared);
  EXPECT_NE(r.stop_reason.find("the scanner delivered"), std::string::npos) << r.stop_reason;
  EXPECT_NE(r.stop_reason.find("it stopped streaming"), std::string::npos) << r.stop_reason;
  EXPECT_EQ(r.picks, 0);  // nothing picked from a half-seen boat
  EXPECT_FALSE(cell->Robot().LatestState().fault);
  const Outcome o = Where(*cell);
  EXPECT_EQ(o.boat, 6);
  EXPECT_EQ(o.lost, 0);
  EXPECT_EQ(o.fixed_collisions, 0);
}

}  // namespace
}  // namespace binpick::control

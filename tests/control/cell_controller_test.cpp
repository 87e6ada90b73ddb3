// The cell controller's transition table, without devices: where each event leads from each
// state, and that what a state does not expect stops the cell.
#include <gtest/gtest.h>

#include <binpick/control/boat_scan.hpp>
#include <binpick/control/cell_controller.hpp>
#include <binpick/hw/errors.hpp>

namespace binpick::control {
namespace {

using S = CellState;

TEST(CellStateMachine, TheClearingCycle) {
  EXPECT_EQ(Next(S::kHome, event::Done{}), S::kLocateTube);
  EXPECT_EQ(Next(S::kLocateTube, event::Done{}), S::kScan);
  EXPECT_EQ(Next(S::kScan, event::Done{}), S::kPerceive);
  EXPECT_EQ(Next(S::kPerceive, event::Done{}), S::kSelect);
  EXPECT_EQ(Next(S::kSelect, event::GraspPlanned{}), S::kPick);
  EXPECT_EQ(Next(S::kPick, event::Picked{}), S::kPlace);
  EXPECT_EQ(Next(S::kPlace, event::Placed{}), S::kMonitor);
  EXPECT_EQ(Next(S::kMonitor, event::Disturbed{false}), S::kSelect);
}

TEST(CellStateMachine, RescansWhenTheQueueEndsOrTheSceneChanged) {
  EXPECT_EQ(Next(S::kSelect, event::QueueEmpty{}), S::kScan);
  EXPECT_EQ(Next(S::kPerceive, event::QueueEmpty{}), S::kScan);
  EXPECT_EQ(Next(S::kMonitor, event::Disturbed{true}), S::kScan);
  EXPECT_EQ(Next(S::kPlace, event::LostInTransit{}), S::kScan);
  EXPECT_EQ(Next(S::kScan, event::LostInTransit{}), S::kScan);  // a jam's pellet lost at the end
}

TEST(CellStateMachine, AnEmptyBoatEndsTheRun) {
  EXPECT_EQ(Next(S::kScan, event::BoatEmpty{}), S::kCleared);
}

TEST(CellStateMachine, AFailedSealIsCheckedForDisturbanceAndARefusalMovesOn) {
  EXPECT_EQ(Next(S::kPick, event::SealFailed{}), S::kMonitor);
  EXPECT_EQ(Next(S::kPick, event::PickRefused{}), S::kSelect);
}

TEST(CellStateMachine, AFaultStopsFromEveryState) {
  for (const S s : {S::kHome, S::kLocateTube, S::kScan, S::kPerceive, S::kSelect, S::kPick,
                    S::kPlace, S::kMonitor}) {
    EXPECT_EQ(Next(s, event::Fault{"device silent"}), S::kStopped) << ToString(s);
  }
}

TEST(CellStateMachine, AnUnexpectedEventStops) {
  EXPECT_EQ(Next(S::kHome, event::Picked{}), S::kStopped);
  EXPECT_EQ(Next(S::kScan, event::Placed{}), S::kStopped);
  EXPECT_EQ(Next(S::kPick, event::Done{}), S::kStopped);
  EXPECT_EQ(Next(S::kMonitor, event::Done{}), S::kStopped);
  // The end states stay ended.
  EXPECT_EQ(Next(S::kCleared, event::Done{}), S::kStopped);
  EXPECT_EQ(Next(S::kStopped, event::Done{}), S::kStopped);
}

TEST(CellStateMachine, EventsDescribeThemselves) {
  EXPECT_EQ(Describe(event::Fault{"the camera did not answer"}),
            "fault: the camera did not answer");
  EXPECT_EQ(Describe(event::Disturbed{true}), "largely disturbed");
  EXPECT_EQ(ToString(S::kLocateTube), "locate tube");
}

}  // namespace
}  // namespace binpick::control

namespace binpick::control {
namespace {

// A boat deeper than the scanner's range allows with this tool: the sweep would drive the cup into
// its walls, so the plan is refused with the figures, before anything moves; the default boat's
// plan stands.
TEST(BoatScanPlan, ABoatTooDeepForTheScannersRangeIsRefusedBeforeAnythingMoves) {
  hw::CellConfig cfg = hw::LoadCellConfig(BINPICK_SCENES_DIR "/cell.yaml");
  hw::ScannerInfo info;
  info.range_min_m = 0.065;
  info.range_max_m = 0.12;
  info.line_width_near_m = 0.04;
  info.line_width_far_m = 0.05;
  EXPECT_FALSE(DefaultBoatScan(cfg, info).empty());
  cfg.boat.wall_height_m = 0.070;
  try {
    DefaultBoatScan(cfg, info);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("walls stand 70.0 mm high"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("too deep"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace binpick::control

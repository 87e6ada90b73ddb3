#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <binpick/hw/device.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/robot.hpp>

namespace binpick::hw {
namespace {

// Records the transitions it is put through; can be told to fail one.
class RecordingDevice final : public Device {
 public:
  RecordingDevice() : Device("test-device") {}
  ~RecordingDevice() override { ShutdownNoThrow(); }

  std::vector<std::string> calls;
  std::vector<std::string>* log = &calls;  // where transitions are recorded
  std::string fail_on;
  void Use() const { RequireActive("use"); }

 protected:
  void OnConfigure() override { Step("configure"); }
  void OnActivate() override { Step("activate"); }
  void OnDeactivate() override { Step("deactivate"); }
  void OnCleanup() override { Step("cleanup"); }

 private:
  void Step(const std::string& name) {
    if (name == fail_on) throw DeviceError(name + " failed");
    log->push_back(name);
  }
};

TEST(Device, LifecycleInOrder) {
  RecordingDevice d;
  EXPECT_EQ(d.State(), LifecycleState::kUnconfigured);
  d.Configure();
  EXPECT_EQ(d.State(), LifecycleState::kInactive);
  d.Activate();
  EXPECT_TRUE(d.IsActive());
  EXPECT_NO_THROW(d.Use());
  d.Deactivate();
  d.Cleanup();
  EXPECT_EQ(d.State(), LifecycleState::kUnconfigured);
  EXPECT_EQ(d.calls, (std::vector<std::string>{"configure", "activate", "deactivate", "cleanup"}));
}

TEST(Device, WrongOrderIsALifecycleError) {
  RecordingDevice d;
  try {
    d.Activate();
    FAIL() << "no exception";
  } catch (const LifecycleError& e) {
    EXPECT_EQ(std::string(e.what()),
              "test-device: cannot activate while unconfigured (needs inactive)");
  }
  try {
    d.Use();
    FAIL() << "no exception";
  } catch (const LifecycleError& e) {
    EXPECT_EQ(std::string(e.what()),
              "test-device: use needs the device active, it is unconfigured");
  }
  EXPECT_TRUE(d.calls.empty());
}

TEST(Device, FailedTransitionLeavesTheState) {
  RecordingDevice d;
  d.fail_on = "configure";
  EXPECT_THROW(d.Configure(), DeviceError);
  EXPECT_EQ(d.State(), LifecycleState::kUnconfigured);
  d.fail_on.clear();
  d.Configure();
  EXPECT_EQ(d.State(), LifecycleState::kInactive);
}

TEST(Device, DestructionShutsDown) {
  std::vector<std::string> calls;
  {
    RecordingDevice d;
    d.log = &calls;  // outlives the device
    d.Configure();
    d.Activate();
    d.fail_on = "cleanup";  // logged, not thrown out of the destructor
  }
  EXPECT_EQ(calls, (std::vector<std::string>{"configure", "activate", "deactivate"}));
}

TEST(Device, ShutdownCleansUpEvenWhenDeactivationFails) {
  std::vector<std::string> calls;
  {
    RecordingDevice d;
    d.log = &calls;
    d.Configure();
    d.Activate();
    d.fail_on = "deactivate";
  }
  EXPECT_EQ(calls, (std::vector<std::string>{"configure", "activate", "cleanup"}));
}

TEST(RobotCommands, HandshakeCodes) {
  EXPECT_EQ(CodeOf(HomeCommand{}), kuka::Command::kHome);
  EXPECT_EQ(CodeOf(ScanCommand{}), kuka::Command::kScan);
  EXPECT_EQ(CodeOf(PickCommand{}), kuka::Command::kPick);
  EXPECT_EQ(static_cast<int>(CodeOf(CalibrateCommand{})), 11);
  EXPECT_EQ(kuka::Acknowledged(kuka::Command::kPick), 7);
  EXPECT_EQ(kuka::Done(kuka::Command::kPick), 8);
  EXPECT_EQ(kuka::Done(kuka::Command::kCameraPose), 4);
}

}  // namespace
}  // namespace binpick::hw

#include <binpick/hw/robot.hpp>

namespace binpick::hw {

namespace kuka {
std::string_view ToString(Command c) {
  switch (c) {
    case Command::kIdle:
      return "idle";
    case Command::kHome:
      return "home";
    case Command::kCameraPose:
      return "camera pose";
    case Command::kScan:
      return "scan";
    case Command::kPick:
      return "pick";
    case Command::kDrop:
      return "drop";
    case Command::kCalibrate:
      return "calibrate";
    case Command::kAcknowledgeFault:
      return "acknowledge fault";
  }
  return "unknown command";
}
}  // namespace kuka

kuka::Command CodeOf(const RobotCommand& command) {
  struct Visitor {
    kuka::Command operator()(const HomeCommand&) const { return kuka::Command::kHome; }
    kuka::Command operator()(const CameraPoseCommand&) const { return kuka::Command::kCameraPose; }
    kuka::Command operator()(const ScanCommand&) const { return kuka::Command::kScan; }
    kuka::Command operator()(const PickCommand&) const { return kuka::Command::kPick; }
    kuka::Command operator()(const DropCommand&) const { return kuka::Command::kDrop; }
    kuka::Command operator()(const CalibrateCommand&) const { return kuka::Command::kCalibrate; }
  };
  return std::visit(Visitor{}, command);
}

std::string_view ToString(CommandStatus status) {
  switch (status) {
    case CommandStatus::kDone:
      return "done";
    case CommandStatus::kRefused:
      return "refused";
    case CommandStatus::kFault:
      return "fault";
    case CommandStatus::kTimeout:
      return "timeout";
    case CommandStatus::kDisconnected:
      return "disconnected";
    case CommandStatus::kStopped:
      return "stopped";
  }
  return "?";
}

}  // namespace binpick::hw

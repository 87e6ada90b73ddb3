#include <cmath>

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

CommandPath PathOf(const RobotCommand& command) {
  CommandPath path;
  const auto finite_pose = [](const Pose& X) { return X.matrix().allFinite(); };
  if (const auto* cam = std::get_if<CameraPoseCommand>(&command)) {
    if (!finite_pose(cam->X_BaseTcp))
      path.invalid = "the camera pose is not finite";
    else
      path.visits = {cam->X_BaseTcp};
  } else if (const auto* scan = std::get_if<ScanCommand>(&command)) {
    if (!(std::abs(scan->length_m) > 0) || !std::isfinite(scan->length_m) ||
        !(scan->speed_mps > 0) || !std::isfinite(scan->speed_mps) ||
        !finite_pose(scan->X_BaseTcp_start)) {
      path.invalid = "a scan needs a finite start pose, a non-zero length and a positive speed";
    } else {
      Pose end = scan->X_BaseTcp_start;
      end.translation().x() += scan->length_m;
      path.visits = {scan->X_BaseTcp_start, end};
    }
  } else if (const auto* pick = std::get_if<PickCommand>(&command)) {
    if (!(pick->approach_m >= 0) || !std::isfinite(pick->approach_m) ||
        !finite_pose(pick->X_BaseTcp_grasp)) {
      path.invalid = "a pick needs a finite grasp pose and an approach distance of zero or more";
    } else {
      Pose above = pick->X_BaseTcp_grasp;
      above.translation() -= pick->approach_m * pick->X_BaseTcp_grasp.linear().col(2);
      path.visits = {above, pick->X_BaseTcp_grasp};
    }
  } else if (const auto* drop = std::get_if<DropCommand>(&command)) {
    if (!(drop->approach_m >= 0) || !std::isfinite(drop->approach_m) ||
        !finite_pose(drop->X_BaseTcp)) {
      path.invalid = "a drop needs a finite pose and an approach distance of zero or more";
    } else {
      Pose above = drop->X_BaseTcp;
      above.translation().z() += drop->approach_m;
      path.visits = {above, drop->X_BaseTcp};
    }
  }
  return path;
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

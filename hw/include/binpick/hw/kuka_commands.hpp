// The command handshake between the PC and the KRL program (PROTOCOL.md). These constants exist
// once in the C++ code; krl/ uses the same values and a test checks the copy.
#pragma once

#include <string_view>

namespace binpick::hw::kuka {

/// $SEN_PREA[7], written by the PC. Commands are odd; the robot acknowledges with the same
/// value in $SEN_PREA[8], reports value + 1 when done, and returns to 0 after the PC writes 0.
enum class Command : int {
  kIdle = 0,        // PC control: the robot waits
  kHome = 1,        // PTP home
  kCameraPose = 3,  // PTP to the pose in [1..6], hold still for the image
  kScan = 5,        // PTP to the start pose in [1..6], LIN along base X by [9] mm at [10] mm/s
  kPick = 7,        // approach above the pose in [1..6] by [9] mm, LIN down, suction, LIN up
  kDrop = 9,        // above the pose in [1..6] by [9] mm, LIN down, suction off, LIN up
  kCalibrate = 11,  // visit the taught calibration poses
  // Extensions (the next odd numbers, PROTOCOL.md's rule):
  kAcknowledgeFault = 13,  // clear a fault the program holds on (a pellet lost in transit)
};

/// $SEN_PREA[8] values the KRL program reports on a fault, while it holds still (PROTOCOL.md
/// names faults but gives them no code; these are binpick's, and krl/ uses the same).
inline constexpr int kStatusFault = -1;       // an unknown command, one while busy, a 0 mid-command
inline constexpr int kStatusVacuumLost = -2;  // the vacuum switch dropped while carrying

/// $SEN_PREA indices (1-based, as in KRL) of the values the PC writes and the robot reports.
inline constexpr int kIndexX = 1;  // [1..6] target pose X Y Z A B C (mm, deg)
inline constexpr int kIndexCommand = 7;
inline constexpr int kIndexStatus = 8;  // written only by the KRL program
inline constexpr int kIndexParameter = 9;
inline constexpr int kIndexSpeed = 10;

/// Status the robot reports when it has acknowledged / finished command c.
constexpr int Acknowledged(Command c) { return static_cast<int>(c); }
constexpr int Done(Command c) { return static_cast<int>(c) + 1; }

std::string_view ToString(Command c);

}  // namespace binpick::hw::kuka

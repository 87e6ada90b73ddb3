// The handshake constants exist once in C++ (kuka_commands.hpp); krl/'s program carries a copy
// in its .dat file. This reads the copy and compares every value.
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include <binpick/hw/kuka_commands.hpp>

namespace binpick::hw {
namespace {

std::map<std::string, int> IntDeclarations(const std::string& file) {
  std::ifstream in(file);
  EXPECT_TRUE(in) << "cannot read " << file;
  const std::regex decl(R"(^\s*DECL\s+INT\s+([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(-?[0-9]+)\s*$)",
                        std::regex::icase);
  std::map<std::string, int> values;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::smatch m;
    if (std::regex_match(line, m, decl)) values[m[1]] = std::stoi(m[2]);
  }
  return values;
}

TEST(KrlConstants, TheProgramUsesTheValuesOfTheCppCode) {
  const auto dat = IntDeclarations(BINPICK_KRL_DIR "/OrientedPickingWithScan.dat");
  const std::map<std::string, int> expected = {
      {"CMD_IDLE", static_cast<int>(kuka::Command::kIdle)},
      {"CMD_HOME", static_cast<int>(kuka::Command::kHome)},
      {"CMD_CAMERA_POSE", static_cast<int>(kuka::Command::kCameraPose)},
      {"CMD_SCAN", static_cast<int>(kuka::Command::kScan)},
      {"CMD_PICK", static_cast<int>(kuka::Command::kPick)},
      {"CMD_DROP", static_cast<int>(kuka::Command::kDrop)},
      {"CMD_CALIBRATE", static_cast<int>(kuka::Command::kCalibrate)},
      {"CMD_ACK_FAULT", static_cast<int>(kuka::Command::kAcknowledgeFault)},
      {"STATUS_FAULT", kuka::kStatusFault},
      {"STATUS_VAC_LOST", kuka::kStatusVacuumLost},
      {"IDX_X", kuka::kIndexX},
      {"IDX_COMMAND", kuka::kIndexCommand},
      {"IDX_STATUS", kuka::kIndexStatus},
      {"IDX_PARAMETER", kuka::kIndexParameter},
      {"IDX_SPEED", kuka::kIndexSpeed},
  };
  for (const auto& [name, value] : expected) {
    const auto it = dat.find(name);
    ASSERT_NE(it, dat.end()) << name << " is not declared in OrientedPickingWithScan.dat";
    EXPECT_EQ(it->second, value) << name << " differs between krl/ and kuka_commands.hpp";
  }
}

// The program's command table (the CASE labels) must be the same set as the C++ commands.
TEST(KrlConstants, TheProgramHandlesEveryCommandAndNoOther) {
  std::ifstream in(BINPICK_KRL_DIR "/OrientedPickingWithScan.src");
  ASSERT_TRUE(in);
  const std::regex label(R"(^\s*CASE\s+([0-9]+)\s*$)", std::regex::icase);
  std::set<int> cases;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::smatch m;
    if (std::regex_match(line, m, label)) cases.insert(std::stoi(m[1]));
  }
  const std::set<int> commands = {static_cast<int>(kuka::Command::kHome),
                                  static_cast<int>(kuka::Command::kCameraPose),
                                  static_cast<int>(kuka::Command::kScan),
                                  static_cast<int>(kuka::Command::kPick),
                                  static_cast<int>(kuka::Command::kDrop),
                                  static_cast<int>(kuka::Command::kCalibrate),
                                  static_cast<int>(kuka::Command::kAcknowledgeFault)};
  EXPECT_EQ(cases, commands);
}

}  // namespace
}  // namespace binpick::hw

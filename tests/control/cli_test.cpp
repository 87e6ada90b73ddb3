#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include <binpick/control/cli.hpp>

namespace binpick::control {
namespace {

const std::string kConfig = std::string(BINPICK_SCENES_DIR) + "/cell.yaml";

struct CliRun {
  int code;
  std::string out;
  std::string err;
};

CliRun Binpick(std::vector<std::string> args) {
  std::ostringstream out;
  std::ostringstream err;
  const int code = RunCli(args, out, err);
  return {code, out.str(), err.str()};
}

TEST(Cli, HelpEverywhere) {
  for (const auto& args : std::vector<std::vector<std::string>>{{"--help"},
                                                                {"robot", "--help"},
                                                                {"robot", "fk", "--help"},
                                                                {"robot", "ik", "--help"},
                                                                {"config", "check", "--help"}}) {
    const CliRun r = Binpick(args);
    EXPECT_EQ(r.code, kExitOk) << args.back() << r.err;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << r.out;
  }
  EXPECT_NE(Binpick({"robot", "ik", "--help"}).out.find("--near"), std::string::npos);
}

TEST(Cli, UsageErrors) {
  EXPECT_EQ(Binpick({}).code, kExitUsage);
  EXPECT_EQ(Binpick({"fly"}).code, kExitUsage);
  const CliRun r = Binpick({"robot", "fk", "1", "2", "3"});
  EXPECT_EQ(r.code, kExitUsage);
  EXPECT_FALSE(r.err.empty());
  EXPECT_EQ(Binpick({"robot", "fk", "0", "-90", "x", "0", "90", "0"}).code, kExitUsage);
}

TEST(Cli, ForwardPrintsTheReferencePoses) {
  const CliRun r = Binpick({"robot", "fk", "0", "-90", "90", "0", "90", "0", "--config", kConfig});
  EXPECT_EQ(r.code, kExitOk) << r.err;
  EXPECT_NE(r.out.find("flange (mm, deg):  X 800.00 Y 0.00 Z 1005.00"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("TCP (mm, deg):     X 800.00 Y 0.00 Z 825.00 A 180.00 B 0.00 C 180.00"),
            std::string::npos)
      << r.out;
  const CliRun flange = Binpick({"robot", "fk", "30", "-90", "90", "0", "90", "0", "--flange"});
  EXPECT_NE(flange.out.find("X 692.82 Y -400.00 Z 1005.00"), std::string::npos) << flange.out;
  EXPECT_EQ(flange.out.find("TCP"), std::string::npos);
}

TEST(Cli, ForwardOutsideLimits) {
  const CliRun r = Binpick({"robot", "fk", "0", "-90", "170", "0", "90", "0", "--flange"});
  EXPECT_EQ(r.code, kExitUnreachable);
  EXPECT_NE(r.out.find("outside the joint limits: A3 = 170.00 deg"), std::string::npos) << r.out;
}

TEST(Cli, InverseListsSolutionsAndChoosesTheNearest) {
  const CliRun r = Binpick({"robot", "ik", "800", "0", "825", "180", "0", "180", "--config",
                            kConfig, "--near", "0", "-90", "90", "0", "90", "0"});
  EXPECT_EQ(r.code, kExitOk) << r.err << r.out;
  EXPECT_NE(r.out.find("solutions within joint limits"), std::string::npos) << r.out;
  EXPECT_NE(
      r.out.find("chosen A1..A6 (deg):     0.00   -90.00    90.00     0.00    90.00     0.00\n"),
      std::string::npos)
      << r.out;
}

TEST(Cli, InverseSaysWhyItIsUnreachable) {
  CliRun r = Binpick({"robot", "ik", "2500", "0", "800", "0", "0", "180", "--flange"});
  EXPECT_EQ(r.code, kExitUnreachable);
  EXPECT_NE(r.out.find("unreachable: out of reach"), std::string::npos) << r.out;
  r = Binpick({"robot", "ik", "-700", "0", "300", "0", "0", "180", "--flange"});
  EXPECT_EQ(r.code, kExitUnreachable);
  EXPECT_NE(r.out.find("unreachable: every solution violates a joint limit"), std::string::npos)
      << r.out;
  r = Binpick({"robot", "ik", "800", "0", "30", "0", "0", "180", "--config", kConfig});
  EXPECT_EQ(r.code, kExitUnreachable);
  EXPECT_NE(r.out.find("unreachable: outside the safety envelope: Z = 30.0 mm is 30.0 mm below"),
            std::string::npos)
      << r.out;
}

TEST(Cli, ConfigCheck) {
  CliRun r = Binpick({"config", "check", kConfig});
  EXPECT_EQ(r.code, kExitOk) << r.err;
  EXPECT_NE(r.out.find(": ok (cell 'binpick-twin')"), std::string::npos) << r.out;

  const auto bad = std::filesystem::temp_directory_path() / "binpick_cli_test_bad.yaml";
  {
    std::ofstream f(bad);
    f << "robot:\n  backend: abb\nsafety: {}\n";
  }
  r = Binpick({"config", "check", bad.string()});
  std::filesystem::remove(bad);
  EXPECT_EQ(r.code, kExitBadConfig);
  EXPECT_NE(r.err.find(bad.string() + ":2: robot.backend: must be one of twin, kuka, got 'abb'"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("calibration: missing (required)"), std::string::npos) << r.err;

  r = Binpick({"config", "check", "/nonexistent.yaml"});
  EXPECT_EQ(r.code, kExitBadConfig);
  EXPECT_NE(r.err.find("cannot open cell configuration '/nonexistent.yaml'"), std::string::npos);
}

}  // namespace
}  // namespace binpick::control

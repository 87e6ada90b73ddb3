#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include <binpick/control/cli.hpp>

#include "test_cli.hpp"

namespace binpick::control {
namespace {

const std::string kConfig = std::string(BINPICK_SCENES_DIR) + "/cell.yaml";

using test::Binpick;
using test::CliRun;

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

// Every class of bad number, on numeric options of several commands (in builds with and without
// the twin): a usage error (exit 2) that names the option, before anything runs.
TEST(Cli, EveryNumericOptionRefusesWhatIsNotAPlainNumberInRange) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> places = {
      {{"robot", "fk", "@", "-90", "90", "0", "90", "0"}, "A1..A6"},
      {{"robot", "ik", "800", "0", "825", "@", "0", "180"}, "XYZABC"},
      {{"robot", "ik", "800", "0", "825", "180", "0", "180", "--near", "0", "@", "90", "0", "90",
        "0"},
       "--near"},
      {{"camera", "grab", "--out", "/tmp/never.png", "--timeout-ms", "@"}, "--timeout-ms"},
      {{"scanner", "grab", "--out", "/tmp/never", "--profiles", "@"}, "--profiles"},
      {{"clear", "--dry-run", "--robot-wait-s", "@"}, "--robot-wait-s"},
      {{"calibrate", "camera", "--views", "@"}, "--views"},
      {{"calibrate", "camera", "--square-mm", "@"}, "--square-mm"},
  };
  for (const char* bad : {"nan", "-nan", "inf", "-inf", "", "1e400", "0x10", "3abc", "1,5"}) {
    for (auto [args, option] : places) {
      for (std::string& a : args)
        if (a == "@") a = bad;
      const CliRun r = Binpick(args);
      EXPECT_EQ(r.code, kExitUsage) << args[0] << " " << option << " '" << bad << "'\n" << r.err;
      // A text that begins with '-' may be taken for an option by the parser: a usage error all the
      // same, not always naming this one.
      if (bad[0] != '-') {
        EXPECT_NE(r.err.find(option), std::string::npos) << option << " " << bad << ": " << r.err;
      }
      EXPECT_TRUE(r.out.empty()) << r.out;
    }
  }
}

TEST(Cli, IntegersAreNeitherWrappedNorSaturatedAndAnglesHaveAPlausibleSize) {
  for (const char* bad : {"-1", "1e23", "1.5", "99999999999999999999"}) {
    const CliRun r = Binpick({"scanner", "grab", "--out", "/tmp/never", "--profiles", bad});
    EXPECT_EQ(r.code, kExitUsage) << bad << r.err;
  }
  const CliRun angle = Binpick({"robot", "fk", "1e20", "-90", "90", "0", "90", "0"});
  EXPECT_EQ(angle.code, kExitUsage);
  EXPECT_NE(angle.err.find("'1e20' deg is outside -720 to 720 deg"), std::string::npos)
      << angle.err;
  const CliRun far = Binpick({"robot", "ik", "1e5", "0", "825", "180", "0", "180"});
  EXPECT_EQ(far.code, kExitUsage);
  EXPECT_NE(far.err.find("X = 100000 mm is outside -10000 to 10000 mm"), std::string::npos)
      << far.err;
  // fk and ik agree on what a usage error is.
  EXPECT_EQ(Binpick({"robot", "ik", "nan", "0", "825", "180", "0", "180"}).code, kExitUsage);
  EXPECT_EQ(Binpick({"robot", "fk", "nan", "-90", "90", "0", "90", "0"}).code, kExitUsage);
}

TEST(Cli, AnUnknownSubcommandIsNamedWithTheNearestKnownOne) {
  const CliRun top = Binpick({"robt", "fk"});
  EXPECT_EQ(top.code, kExitUsage);
  EXPECT_NE(top.err.find("unknown subcommand 'robt' of 'binpick' (did you mean 'robot'?)"),
            std::string::npos)
      << top.err;
  const CliRun nested = Binpick({"--log-level", "error", "robot", "fkk", "0"});
  EXPECT_NE(nested.err.find("unknown subcommand 'fkk' of 'binpick robot' (did you mean 'fk'?)"),
            std::string::npos)
      << nested.err;
  const CliRun far = Binpick({"krl", "zzzzzzzz"});
  EXPECT_NE(far.err.find("unknown subcommand 'zzzzzzzz' of 'binpick krl'; the subcommands are"),
            std::string::npos)
      << far.err;
  EXPECT_EQ(far.err.find("did you mean"), std::string::npos) << far.err;
  // A positional argument is not a subcommand.
  EXPECT_EQ(Binpick({"robot", "fk", "0", "-90", "90", "0", "90", "0"}).code, kExitOk);
}

}  // namespace
}  // namespace binpick::control

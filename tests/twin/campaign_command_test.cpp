// binpick campaign on the twin: a job run twice gives the same result, written whole and last;
// the merge of a small campaign names what is missing; a job of its own pellet size runs with
// a configuration of that size.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>

namespace binpick::control {
namespace {

nlohmann::json ReadJson(const std::filesystem::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

TEST(CampaignCommand, AJobRunTwiceGivesTheSameResultAndTheMergeNamesWhatIsMissing) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("binpick_campaign_test_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  const std::string manifest = (dir / "m.jsonl").string();
  std::ostringstream o, e;
  ASSERT_EQ(RunCli({"campaign", "plan", "--out", manifest, "--results", (dir / "r").string(),
                    "--seeds", "3..4", "--pellets", "2", "--size", "10x12"},
                   o, e),
            kExitOk)
      << e.str();
  ASSERT_EQ(RunCli({"campaign", "run", "--manifest", manifest, "--index", "0"}, o, e), kExitOk)
      << e.str();
  const std::filesystem::path folder = dir / "r" / "clear-cell-d10x12-p2-l1-s3";
  const nlohmann::json first = ReadJson(folder / "result.json");
  ASSERT_EQ(RunCli({"campaign", "run", "--manifest", manifest, "--index", "0"}, o, e), kExitOk)
      << e.str();
  const nlohmann::json second = ReadJson(folder / "result.json");
  EXPECT_EQ(first["status"], "done");
  EXPECT_TRUE(first["report"]["success"].get<bool>()) << first.dump(2);
  // The same boat, the same outcome (the twin is deterministic for a seed); only wall times
  // differ.
  for (const char* key : {"pellets_in_collector", "attempts", "picks", "scans", "sim_time_s",
                          "cycle_time_s_mean", "pellets_lost", "collisions"})
    EXPECT_EQ(first["report"][key], second["report"][key]) << key;
  // Its own pellet: the configuration it ran with says so, with the tube's clearance kept.
  const hw::CellConfig cfg = hw::LoadCellConfig((folder / "config.yaml").string());
  EXPECT_DOUBLE_EQ(cfg.pellet.diameter_m, 0.010);
  EXPECT_DOUBLE_EQ(cfg.pellet.length_m, 0.012);
  EXPECT_NEAR(cfg.tube.inner_diameter_m, 0.011, 1e-12);
  // No staging or temporary file left in the job's folder.
  for (const auto& entry : std::filesystem::recursive_directory_iterator(folder))
    EXPECT_EQ(entry.path().filename().string().find(".binpick"), std::string::npos) << entry.path();
  // Job 1 never ran: the merge names it and fails; --missing lists it for a resume.
  std::ostringstream missing;
  EXPECT_EQ(RunCli({"campaign", "merge", "--manifest", manifest, "--missing"}, missing, e),
            kExitOk);
  EXPECT_EQ(missing.str(), "1\n");
  std::ostringstream merged;
  EXPECT_EQ(RunCli({"campaign", "merge", "--manifest", manifest}, merged, e), kExitFailure);
  EXPECT_NE(merged.str().find("2 jobs: 1 done, 1 missing, 0 failed"), std::string::npos)
      << merged.str();
  const nlohmann::json table = ReadJson(dir / "campaign.json");
  EXPECT_EQ(table["missing"], nlohmann::json::array({1}));
  EXPECT_TRUE(std::filesystem::exists(dir / "campaign.png"));
  // An index the manifest does not have is a usage error naming the range.
  std::ostringstream err;
  EXPECT_EQ(RunCli({"campaign", "run", "--manifest", manifest, "--index", "2"}, o, err),
            kExitUsage);
  EXPECT_NE(err.str().find("outside 0 to 1"), std::string::npos) << err.str();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace binpick::control

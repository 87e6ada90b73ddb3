// Campaigns as data: the plan's jobs, the manifest read back strictly, the merge's figures on
// results whose answer is known.
#include "campaign.hpp"

#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <binpick/hw/errors.hpp>

namespace binpick::control::internal {
namespace {

CampaignSpec Spec() {
  CampaignSpec s;
  s.first_seed = 4;
  s.last_seed = 6;
  s.pellets = {5, 20};
  s.sizes_mm = {{12, 14}, {10, 12}};
  s.configs = {"/cell/cell.yaml"};
  s.results = "/campaign/results";
  return s;
}

TEST(Campaign, APlanIsEveryCombinationWithSeedsInnermostAndIdsThatAreFolders) {
  const std::vector<CampaignJob> jobs = PlanCampaign(Spec());
  ASSERT_EQ(jobs.size(), 12u);  // 2 sizes x 2 counts x 3 seeds
  std::set<std::string> ids;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    EXPECT_EQ(jobs[i].index, static_cast<int>(i));
    EXPECT_EQ(jobs[i].seed, 4u + i % 3);
    EXPECT_EQ(jobs[i].folder, std::filesystem::path("/campaign/results") / jobs[i].Id());
    ids.insert(jobs[i].Id());
  }
  EXPECT_EQ(ids.size(), 12u);
  EXPECT_EQ(jobs[0].Id(), "clear-cell-d12x14-p5-l1-s4");
  EXPECT_EQ(jobs[11].Id(), "clear-cell-d10x12-p20-l1-s6");
  EXPECT_EQ(jobs[0].Variant(), jobs[2].Variant());  // only the seed differs
  EXPECT_NE(jobs[0].Variant(), jobs[3].Variant());
  CampaignSpec bad = Spec();
  bad.last_seed = 3;
  EXPECT_THROW(PlanCampaign(bad), Error);
  bad = Spec();
  bad.kind = "scan";
  EXPECT_THROW(PlanCampaign(bad), Error);
  bad = Spec();
  bad.configs = {"/a/cell.yaml", "/b/cell.yaml"};  // the same name: the same ids
  EXPECT_THROW(PlanCampaign(bad), Error);
  bad = Spec();
  bad.pellets = {5, 5};  // the same jobs twice
  EXPECT_THROW(PlanCampaign(bad), Error);
  bad = Spec();
  bad.first_seed = bad.last_seed = 9223372036854775808u;  // past what a manifest holds
  EXPECT_THROW(PlanCampaign(bad), Error);
  // Two configurations (a calibration's variants): every job of each.
  CampaignSpec two = Spec();
  two.configs = {"/cell/nominal.yaml", "/cell/as-built.yaml"};
  const std::vector<CampaignJob> both = PlanCampaign(two);
  ASSERT_EQ(both.size(), 24u);
  EXPECT_EQ(both[0].Id(), "clear-nominal-d12x14-p5-l1-s4");
  EXPECT_EQ(both[12].Id(), "clear-as-built-d12x14-p5-l1-s4");
  EXPECT_NE(both[0].Variant(), both[12].Variant());
}

TEST(Campaign, AManifestReadsBackAndItsMistakesNameTheLine) {
  const std::vector<CampaignJob> jobs = PlanCampaign(Spec());
  std::string text;
  for (const CampaignJob& j : jobs) text += JobLine(j) + "\n";
  const std::vector<CampaignJob> back = ParseManifest(text, "m.jsonl");
  ASSERT_EQ(back.size(), jobs.size());
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    EXPECT_EQ(back[i].Id(), jobs[i].Id());
    EXPECT_EQ(back[i].folder, jobs[i].folder);
    EXPECT_EQ(back[i].config, jobs[i].config);
    EXPECT_DOUBLE_EQ(back[i].diameter_mm, jobs[i].diameter_mm);
  }
  const std::string first = JobLine(jobs[0]);
  const auto message = [](const std::string& t) {
    try {
      ParseManifest(t, "m.jsonl");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(first + "\n{not json\n"), "m.jsonl:2: not a JSON object");
  EXPECT_NE(message(JobLine(jobs[1])).find("m.jsonl:1: index 1 where 0 belongs"),
            std::string::npos);
  EXPECT_NE(message(first + "\n" + first).find("m.jsonl:2: index 0 where 1 belongs"),
            std::string::npos);
  nlohmann::json j = nlohmann::json::parse(first);
  j["seed"] = 1.5;
  EXPECT_NE(message(j.dump()).find("m.jsonl:1: seed: expected an integer"), std::string::npos);
  j = nlohmann::json::parse(first);
  j["id"] = "another";
  EXPECT_NE(message(j.dump()).find("is not the job's"), std::string::npos);
  j = nlohmann::json::parse(first);
  j["pellet_length_mm"] = 0;
  EXPECT_NE(message(j.dump()).find("both 0 or both a size"), std::string::npos);
  EXPECT_EQ(message("\n\n"), "m.jsonl: no jobs");
}

TEST(Campaign, SizesAreDiameterByLengthInMillimetres) {
  EXPECT_EQ(ParseSize("12x14"), std::make_pair(12.0, 14.0));
  EXPECT_EQ(ParseSize("8.5x10"), std::make_pair(8.5, 10.0));
  EXPECT_THROW(ParseSize("12"), Error);
  EXPECT_THROW(ParseSize("nanx14"), Error);
  EXPECT_THROW(ParseSize("12x"), Error);
  EXPECT_THROW(ParseSize("0.5x14"), Error);
}

TEST(Campaign, ASizeMayGiveTheTubesBoreClearanceAndThenItIsPartOfTheJob) {
  const CampaignSpec::Size plain = ParseSizeSpec("16x20");
  EXPECT_EQ(plain.diameter_mm, 16.0);
  EXPECT_EQ(plain.length_mm, 20.0);
  EXPECT_EQ(plain.bore_clearance_mm, 0.0);
  const CampaignSpec::Size tight = ParseSizeSpec("8x10+0.5");
  EXPECT_EQ(tight.diameter_mm, 8.0);
  EXPECT_EQ(tight.length_mm, 10.0);
  EXPECT_EQ(tight.bore_clearance_mm, 0.5);
  EXPECT_THROW(ParseSizeSpec("8x10+0.1"), Error);  // below 0.2 mm
  EXPECT_THROW(ParseSizeSpec("8x10+"), Error);
  EXPECT_THROW(ParseSizeSpec("8x10+x"), Error);
  CampaignSpec s = Spec();
  s.sizes_mm = {ParseSizeSpec("8x10+0.5"), ParseSizeSpec("8x10+1.5")};
  const std::vector<CampaignJob> jobs = PlanCampaign(s);
  ASSERT_EQ(jobs.size(), 12u);
  EXPECT_NE(jobs[0].Id().find("d8x10c0.5-"), std::string::npos) << jobs[0].Id();
  EXPECT_NE(jobs[6].Id().find("d8x10c1.5-"), std::string::npos) << jobs[6].Id();
  EXPECT_NE(jobs[0].Variant(), jobs[6].Variant());
  // Through the manifest and back.
  std::string text;
  for (const CampaignJob& j : jobs) text += JobLine(j) + "\n";
  const std::vector<CampaignJob> read = ParseManifest(text, "m.jsonl");
  ASSERT_EQ(read.size(), jobs.size());
  EXPECT_EQ(read[6].bore_clearance_mm, 1.5);
  EXPECT_EQ(read[6].Id(), jobs[6].Id());
}

TEST(Campaign, WilsonsIntervalHasItsKnownValues) {
  EXPECT_EQ(Wilson95(0, 0), std::make_pair(0.0, 1.0));
  const auto [lo10, hi10] = Wilson95(10, 10);
  EXPECT_NEAR(lo10, 0.7225, 1e-4);
  EXPECT_DOUBLE_EQ(hi10, 1.0);
  const auto [lo5, hi5] = Wilson95(5, 10);
  EXPECT_NEAR(lo5, 0.2366, 1e-4);
  EXPECT_NEAR(hi5, 0.7634, 1e-4);
}

TEST(Campaign, TheMergeCountsWhatTheResultsSayAndNamesWhatIsMissingOrFailed) {
  CampaignSpec s;
  s.first_seed = 1;
  s.last_seed = 4;
  s.configs = {"/cell/cell.yaml"};
  s.results = "/r";
  const std::vector<CampaignJob> jobs = PlanCampaign(s);
  const auto done = [](bool cleared, int picks, int attempts, double cycle) {
    return nlohmann::json{{"status", "done"},
                          {"wall_time_s", 10.0},
                          {"report",
                           {{"success", cleared},
                            {"pellets_initial", 5},
                            {"pellets_in_collector", cleared ? 5 : 4},
                            {"pellets_lost", 0},
                            {"collisions", 0},
                            {"attempts", attempts},
                            {"picks", picks},
                            {"cycle_time_s_mean", cycle}}}};
  };
  std::vector<nlohmann::json> results = {done(true, 5, 5, 6.0),
                                         done(false, 4, 5, 8.0),
                                         nullptr,
                                         {{"status", "failed"}, {"error", "boom"}}};
  const CampaignTable t = MergeCampaign(jobs, results);
  EXPECT_EQ(t.missing, std::vector<int>{2});
  EXPECT_EQ(t.failed, std::vector<int>{3});
  const nlohmann::json& totals = t.json["totals"];
  EXPECT_EQ(totals["done"], 2);
  EXPECT_EQ(totals["boats"], 2);
  EXPECT_EQ(totals["boats_cleared"], 1);
  EXPECT_DOUBLE_EQ(totals["grasp_success"].get<double>(), 0.9);
  EXPECT_DOUBLE_EQ(totals["cycle_time_s_mean"].get<double>(), 7.0);
  ASSERT_EQ(t.json["variants"].size(), 1u);
  const nlohmann::json& v = t.json["variants"][0];
  EXPECT_DOUBLE_EQ(v["clearance"].get<double>(), 0.5);
  EXPECT_NEAR(v["clearance_ci95"][0].get<double>(), 0.0945, 1e-4);  // Wilson, 1 of 2
  EXPECT_NEAR(v["cycle_time_s_ci95_half"].get<double>(), 1.959964 * std::sqrt(2.0) / std::sqrt(2.0),
              1e-9);  // sd of {6, 8} is sqrt(2)
  EXPECT_NE(t.markdown.find("Missing (no result): 2"), std::string::npos) << t.markdown;
  EXPECT_NE(t.markdown.find("Failed (the command failed): 3"), std::string::npos);
  EXPECT_EQ(t.json["jobs"][3]["error"], "boom");
}

}  // namespace
}  // namespace binpick::control::internal

// Campaigns: many seeded jobs (clearings, perception evaluations) as data, so that any engine can
// run them (this machine, a Slurm job array) and one merge tabulates them. Private to control/.
//
// - A manifest is one line of JSON per job (JobLine), written by `binpick campaign plan` from a
//   compact description (CampaignSpec): every combination of seed, pellet count and pellet size.
// - `binpick campaign run --manifest M --index I` runs job I alone into its own folder and writes
//   its result.json last, whole (hw::WriteFileWhole): a job run twice gives the same result and
//   never a half-written one.
// - `binpick campaign merge` reads every job's result, names the jobs missing or failed, and writes
//   the table (Markdown, JSON) and a chart (PNG).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/result.hpp>

namespace binpick::control::internal {

struct CampaignJob {
  int index = 0;
  std::string kind = "clear";  // clear | eval-perception
  std::uint64_t seed = 1;
  int pellets = 5;
  int layers = 1;
  int scenes = 1;            // eval-perception: scenes from the seed on
  double diameter_mm = 0.0;  // 0: the configuration's pellet
  double length_mm = 0.0;
  double bore_clearance_mm = 0.0;  // the tube's bore over the diameter; 0: the configuration's
  std::string config;              // the cell configuration (an absolute path)
  std::string twin_truth;          // the twin as built ("" : the configuration itself)
  std::filesystem::path folder;    // the job's own, under the campaign's results

  /// "clear-cell-d12x14-p5-l1-s3" (kind, the configuration's file stem, size, count, layers,
  /// seed): unique within a campaign, a folder name.
  std::string Id() const;
  /// What a job shares with the others of its variant: all but the seed.
  std::string Variant() const;
  bool OwnSize() const { return diameter_mm > 0.0; }
};

struct CampaignSpec {
  std::string kind = "clear";
  std::uint64_t first_seed = 1;
  std::uint64_t last_seed = 1;
  std::vector<int> pellets{5};
  struct Size {
    double diameter_mm = 0.0;
    double length_mm = 0.0;
    double bore_clearance_mm = 0.0;  // 0: the configuration's
  };
  std::vector<Size> sizes_mm;  // empty: the config's
  int layers = 1;
  int scenes = 1;
  std::vector<std::string> configs;  // each a variant (calibrations, cells); file stems unique
  std::string twin_truth;
  std::filesystem::path results;
};

/// The value of a parse (hw/numbers.hpp), or binpick::Error naming `what` and why not.
template <class T>
T OrThrow(Result<T> r, const std::string& what) {
  if (!r) throw Error(what + ": " + r.Error());
  return *r;
}

/// Every combination of configuration, size, pellet count and seed (seeds innermost), indices
/// from 0.
std::vector<CampaignJob> PlanCampaign(const CampaignSpec& spec);
/// One line of JSON (no newline).
std::string JobLine(const CampaignJob& job);
/// The manifest's jobs; throws binpick::Error naming the file, line and key of what is wrong
/// (indices must be 0, 1, 2 ... in order, ids unique).
std::vector<CampaignJob> ParseManifest(const std::string& text, const std::string& file);
std::vector<CampaignJob> ReadManifest(const std::filesystem::path& file);
/// "12x14" or "12.5x14" (mm) as diameter and length; throws binpick::Error.
std::pair<double, double> ParseSize(const std::string& text);
/// A size as ParseSize reads it, or "8x10+0.5": with the tube's bore 0.5 mm over the diameter
/// (0.2 to 5 mm); throws binpick::Error.
CampaignSpec::Size ParseSizeSpec(const std::string& text);

/// A job's result.json as the merge reads it (a null json when there is none or it does not
/// parse: the job is then missing).
nlohmann::json ReadResult(const CampaignJob& job);

struct CampaignTable {
  nlohmann::json json;       // jobs, variants, totals, missing, failed
  std::string markdown;      // the same as tables
  std::vector<int> missing;  // no result
  std::vector<int> failed;   // a result that says the command failed
};
/// The table of the jobs' results (as ReadResult gives them, in the jobs' order).
CampaignTable MergeCampaign(const std::vector<CampaignJob>& jobs,
                            const std::vector<nlohmann::json>& results);
/// A PNG chart of the table: per variant, the clearance and grasp success (%, bars with their 95 %
/// intervals) and the mean cycle (s), each bar labelled with its value.
void WriteCampaignChart(const CampaignTable& table, const std::filesystem::path& file);
/// A PNG chart per boat (the clearing jobs, in the jobs' order): above, its mean cycle (s a
/// pellet); below, its pick attempts per pellet; a boat not cleared marked red under its bars.
void WriteBoatsChart(const CampaignTable& table, const std::filesystem::path& file);

/// Wilson's 95 % interval of `k` successes in `n` trials, as fractions.
std::pair<double, double> Wilson95(int k, int n);

}  // namespace binpick::control::internal

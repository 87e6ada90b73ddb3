// binpick campaign plan|run|merge: seeded jobs as data (control/src/campaign.hpp), run one at a
// time by any engine (ci/campaign: this machine, or a Slurm job array), merged into one table.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <ostream>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/numbers.hpp>

#include "campaign.hpp"
#include "commands.hpp"
#include "config_edit.hpp"

namespace binpick::control::internal {

namespace {

struct PlanArgs {
  std::string out;
  std::string results;
  std::string kind = "clear";
  std::string seeds = "1..10";
  std::vector<int> pellets{5};
  std::vector<std::string> sizes;
  int layers = 1;
  int scenes = 1;
  std::vector<std::string> configs;
  std::string twin_truth;
};

// "3..40" or "7".
std::pair<std::uint64_t, std::uint64_t> ParseSeeds(const std::string& text) {
  const std::size_t dots = text.find("..");
  if (dots == std::string::npos) {
    const std::uint64_t s = OrThrow(ParseUnsigned(text, INT64_MAX), "--seeds");
    return {s, s};
  }
  return {OrThrow(ParseUnsigned(text.substr(0, dots), INT64_MAX), "--seeds (first)"),
          OrThrow(ParseUnsigned(text.substr(dots + 2), INT64_MAX), "--seeds (last)")};
}

int Plan(CliContext& ctx, const PlanArgs& a) {
  CampaignSpec s;
  s.kind = a.kind;
  std::tie(s.first_seed, s.last_seed) = ParseSeeds(a.seeds);
  s.pellets = a.pellets;
  for (const std::string& size : a.sizes) s.sizes_mm.push_back(ParseSizeSpec(size));
  s.layers = a.layers;
  s.scenes = a.scenes;
  s.configs = a.configs;
  s.twin_truth = a.twin_truth;
  s.results = a.results;
  // The configurations load now, not on a node an hour later.
  for (const std::string& c : a.configs) hw::LoadCellConfig(c);
  if (!a.twin_truth.empty()) hw::LoadCellConfig(a.twin_truth);
  const std::vector<CampaignJob> jobs = PlanCampaign(s);
  std::string text;
  for (const CampaignJob& j : jobs) text += JobLine(j) + "\n";
  if (const std::filesystem::path parent = std::filesystem::path(a.out).parent_path();
      !parent.empty())
    std::filesystem::create_directories(parent);
  hw::WriteFileWhole(a.out, text);
  ctx.out << "wrote " << a.out << ": " << jobs.size() << " jobs (indices 0 to " << jobs.size() - 1
          << "), results under " << std::filesystem::absolute(a.results).lexically_normal().string()
          << "\n";
  return kExitOk;
}

// The job's configuration: the campaign's, or a copy with the job's pellet, a tube bore that
// keeps the configuration's clearance over the diameter (or the job's own), and a cup no wider
// than the pellet less 3 mm (a site fits a smaller cup for a smaller pellet: an end face must
// have room round the cup's lip to seal).
std::string JobConfig(const CampaignJob& job, const std::string& source, const char* name) {
  if (!job.OwnSize()) return source;
  const hw::CellConfig cfg = hw::LoadCellConfig(source);
  const double clearance_mm = job.bore_clearance_mm > 0
                                  ? job.bore_clearance_mm
                                  : (cfg.tube.inner_diameter_m - cfg.pellet.diameter_m) * 1e3;
  const double cup_mm = std::min(cfg.gripper.cup_diameter_m * 1e3, job.diameter_mm - 3.0);
  std::string text = hw::ReadRegularFile(source, 1u << 20);
  text = SetYamlValue(text, "pellet.diameter_mm", FormatNumber(job.diameter_mm));
  text = SetYamlValue(text, "pellet.length_mm", FormatNumber(job.length_mm));
  text = SetYamlValue(text, "tube.inner_diameter_mm", FormatNumber(job.diameter_mm + clearance_mm));
  text = SetYamlValue(text, "gripper.cup_diameter_mm", FormatNumber(cup_mm));
  const std::filesystem::path file = job.folder / name;
  hw::WriteFileWhole(file, text);
  hw::LoadCellConfig(file.string());  // what the job runs with is a valid configuration
  return file.string();
}

int RunJob(CliContext& ctx, const std::string& manifest, int index) {
  const std::vector<CampaignJob> jobs = ReadManifest(manifest);
  if (index < 0) {
    const char* task = std::getenv("SLURM_ARRAY_TASK_ID");
    if (!task) {
      ctx.err << "binpick campaign run: --index not given and SLURM_ARRAY_TASK_ID not set\n";
      return kExitUsage;
    }
    // A cluster's MaxArraySize bounds an array's indices: ci/campaign submits a long manifest as
    // several arrays, each told where its indices start.
    const char* offset = std::getenv("BINPICK_CAMPAIGN_OFFSET");
    index = static_cast<int>(
        OrThrow(ParseInteger(task, 0, 10000000), "SLURM_ARRAY_TASK_ID") +
        (offset ? OrThrow(ParseInteger(offset, 0, 10000000), "BINPICK_CAMPAIGN_OFFSET") : 0));
  }
  if (index < 0 || index >= static_cast<int>(jobs.size())) {
    ctx.err << "binpick campaign run: --index " << index << " is outside 0 to " << jobs.size() - 1
            << " (" << manifest << ")\n";
    return kExitUsage;
  }
  const CampaignJob& job = jobs[static_cast<std::size_t>(index)];
  // An earlier run's result and report go first: a run that fails early must not find them.
  std::filesystem::remove(job.folder / "result.json");
  std::filesystem::remove_all(job.folder / "report");
  std::filesystem::remove_all(job.folder / "eval");
  std::filesystem::create_directories(job.folder);
  // The job's command: the pile's options, then the kind's own.
  std::vector<std::string> args = {job.kind,
                                   "--config",
                                   JobConfig(job, job.config, "config.yaml"),
                                   "--pellets",
                                   std::to_string(job.pellets),
                                   "--layers",
                                   std::to_string(job.layers),
                                   "--seed",
                                   std::to_string(job.seed)};
  if (job.kind == "clear") {
    args.insert(args.end(), {"--report", (job.folder / "report").string()});
  } else {
    args.insert(args.end(),
                {"--scenes", std::to_string(job.scenes), "--out", (job.folder / "eval").string()});
  }
  if (!job.twin_truth.empty())
    args.insert(args.end(), {"--twin-truth", JobConfig(job, job.twin_truth, "twin_truth.yaml")});
  ctx.err << "campaign job " << index << " (" << job.Id() << "): binpick";
  for (const std::string& a : args) ctx.err << " " << a;
  ctx.err << "\n" << std::flush;
  std::ostringstream out;
  std::ostringstream err;
  const auto t0 = std::chrono::steady_clock::now();
  const int code = RunCli(args, out, err);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  hw::WriteFileWhole(job.folder / "job.log", out.str() + err.str());
  const std::filesystem::path report = job.kind == "clear"
                                           ? job.folder / "report" / "report.json"
                                           : job.folder / "eval" / "eval_perception.json";
  nlohmann::json result = nlohmann::json::parse(JobLine(job));
  result["exit_code"] = code;
  result["wall_time_s"] = wall;
  std::error_code e;
  // A clearing that did not clear is a result (exit 1 with its report); no report is a failure.
  if (std::filesystem::is_regular_file(report, e)) {
    nlohmann::json r = nlohmann::json::parse(hw::ReadRegularFile(report, 256u << 20));
    if (job.kind == "eval-perception") r.erase("per_scene");  // the table needs the summary
    if (r.contains("log")) r.erase("log");
    result["status"] = "done";
    result["report"] = std::move(r);
  } else {
    result["status"] = "failed";
    std::string last = err.str();
    while (!last.empty() && last.back() == '\n') last.pop_back();
    const std::size_t nl = last.rfind('\n');
    result["error"] = nl == std::string::npos ? last : last.substr(nl + 1);
  }
  hw::WriteFileWhole(job.folder / "result.json", result.dump(2) + "\n");  // last, whole
  ctx.out << "campaign job " << index << " (" << job.Id()
          << "): " << result["status"].get<std::string>() << ", exit code " << code << ", "
          << static_cast<int>(wall + 0.5) << " s wall\n";
  return result["status"] == "done" ? kExitOk : kExitFailure;
}

int Merge(CliContext& ctx, const std::string& manifest, const std::string& out_dir,
          bool missing_only, bool require_cleared) {
  const std::vector<CampaignJob> jobs = ReadManifest(manifest);
  std::vector<nlohmann::json> results;
  results.reserve(jobs.size());
  for (const CampaignJob& j : jobs) results.push_back(ReadResult(j));
  const CampaignTable t = MergeCampaign(jobs, results);
  if (missing_only) {
    // For a resume: the indices to run again, as sbatch --array takes them.
    std::vector<int> again = t.missing;
    again.insert(again.end(), t.failed.begin(), t.failed.end());
    std::sort(again.begin(), again.end());
    std::string list;
    for (int i : again) list += (list.empty() ? "" : ",") + std::to_string(i);
    ctx.out << list << "\n";
    return kExitOk;
  }
  const std::string dir =
      out_dir.empty() ? std::filesystem::path(manifest).parent_path().string() : out_dir;
  hw::OutputSet outputs(dir.empty() ? "." : dir,
                        {"campaign.md", "campaign.json", "campaign.png", "campaign-boats.png"});
  hw::WriteFileWhole(
      outputs.Stage("campaign.md"),
      t.markdown +
          "\ncampaign.png: per variant (numbered as in the variants table), green "
          "the boats cleared (%), blue the grasp success (%), each with its 95 % "
          "interval, orange the mean cycle (s a pellet, scaled to the longest, at least 1 s); "
          "purple the recall and blue the precision for eval-perception.\n"
          "campaign-boats.png: per boat (the clearings in the jobs' order, seeds under them), "
          "above its mean cycle (s a pellet, orange), below its pick attempts per pellet (blue); "
          "a red mark under a boat that was not cleared.\n");
  hw::WriteFileWhole(outputs.Stage("campaign.json"), t.json.dump(2) + "\n");
  WriteCampaignChart(t, outputs.Stage("campaign.png"));
  WriteBoatsChart(t, outputs.Stage("campaign-boats.png"));
  const std::vector<std::filesystem::path> written = outputs.Commit();
  ctx.out << t.markdown.substr(0, t.markdown.find("## Variants")) << "wrote";
  for (const std::filesystem::path& p : written) ctx.out << " " << p.string();
  ctx.out << "\n";
  if (!t.missing.empty() || !t.failed.empty()) return kExitFailure;
  if (require_cleared) {
    const nlohmann::json& total = t.json.at("totals");
    const int boats = total.value("boats", 0);
    const int cleared = total.value("boats_cleared", 0);
    const int lost = total.value("lost", 0);
    const int collisions = total.value("collisions", 0);
    if (boats == 0) {
      ctx.err << "binpick campaign merge: --require-cleared, and no clearing job is done\n";
      return kExitFailure;
    }
    if (cleared < boats || lost > 0 || collisions > 0) {
      ctx.err << "binpick campaign merge: " << cleared << " of " << boats << " boats cleared, "
              << lost << " pellets lost, " << collisions
              << " collisions (--require-cleared: every boat, none lost, none)\n";
      return kExitFailure;
    }
  }
  return kExitOk;
}

}  // namespace

void AddCampaignCommands(CLI::App& app, CliContext& ctx) {
  CLI::App* campaign = app.add_subcommand(
      "campaign",
      "Many seeded jobs (clearings, perception evaluations) as a manifest that any engine runs "
      "one job at a time (ci/campaign: this machine or a Slurm job array), then one table");
  campaign->require_subcommand(1);

  auto p = std::make_shared<PlanArgs>();
  p->configs = {hw::DefaultConfigPath().string()};
  CLI::App* plan = campaign->add_subcommand(
      "plan", "Write the manifest: one line of JSON per job, every size x pellet count x seed");
  plan->add_option("--out", p->out, "the manifest to write")->required();
  plan->add_option("--results", p->results,
                   "the folder the jobs' results go to (shared on a "
                   "cluster)")
      ->required();
  plan->add_option("--kind", p->kind, "clear or eval-perception")
      ->check(CLI::IsMember({"clear", "eval-perception"}))
      ->capture_default_str();
  plan->add_option("--seeds", p->seeds, "FIRST..LAST (or one seed)")->capture_default_str();
  plan->add_option("--pellets", p->pellets, "pellet counts (each a variant)")
      ->check(CLI::Range(1, 1000))
      ->expected(1, 100)
      ->capture_default_str();
  plan->add_option("--size", p->sizes,
                   "pellet sizes DIAMETERxLENGTH in mm, e.g. 12x14 10x12 (each a variant; the "
                   "tube keeps the configuration's clearance, or DxL+C: the bore C mm over the "
                   "diameter; the cup at most the diameter less 3 mm); default the "
                   "configuration's")
      ->expected(0, 100);
  plan->add_option("--layers", p->layers, "levels the pellets fall from (1 to 3)")
      ->check(CLI::Range(1, 3))
      ->capture_default_str();
  plan->add_option("--scenes", p->scenes, "eval-perception: scenes per job")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  plan->add_option("--config", p->configs,
                   "cell configurations (each a variant: calibrations, cells; their file names "
                   "differ)")
      ->expected(1, 100)
      ->capture_default_str();
  plan->add_option("--twin-truth", p->twin_truth,
                   "the twin as built (default: the configuration itself)");
  plan->callback([&ctx, p] { Guarded(ctx, [&ctx, p] { return Plan(ctx, *p); })(); });

  auto manifest = std::make_shared<std::string>();
  auto index = std::make_shared<int>(-1);
  CLI::App* run = campaign->add_subcommand(
      "run",
      "Run one job of the manifest into its own folder; its result.json is written last, "
      "whole");
  run->add_option("--manifest", *manifest, "the manifest")->required();
  run->add_option("--index", *index,
                  "the job (from 0); default $SLURM_ARRAY_TASK_ID (plus $BINPICK_CAMPAIGN_OFFSET), "
                  "as in a Slurm job array")
      ->check(CLI::Range(0, 10000000));
  run->callback([&ctx, manifest, index] {
    Guarded(ctx, [&ctx, manifest, index] { return RunJob(ctx, *manifest, *index); })();
  });

  auto merge_manifest = std::make_shared<std::string>();
  auto merge_out = std::make_shared<std::string>();
  auto missing = std::make_shared<bool>(false);
  CLI::App* merge = campaign->add_subcommand(
      "merge",
      "Read every job's result and write campaign.md, campaign.json, campaign.png and "
      "campaign-boats.png; "
      "exit 1 when jobs are missing or failed (they are named)");
  auto merge_dir = std::make_shared<std::string>();
  merge->add_option("dir", *merge_dir,
                    "a campaign's folder: its manifest.jsonl, and the table written there");
  merge->add_option("--manifest", *merge_manifest, "the manifest (default DIR/manifest.jsonl)");
  merge->add_option("--out", *merge_out, "where the table goes (default: beside the manifest)");
  merge->add_flag("--missing", *missing,
                  "only print the indices missing or failed, comma-separated (for a resume)");
  auto require_cleared = std::make_shared<bool>(false);
  merge->add_flag("--require-cleared", *require_cleared,
                  "exit 1 also unless every boat was cleared with no pellet lost and no collision");
  merge->callback([&ctx, merge_manifest, merge_out, missing, merge_dir, require_cleared] {
    if (merge_manifest->empty() && merge_dir->empty()) {
      ctx.err << "binpick campaign merge: give the campaign's folder or --manifest\nRun with "
                 "--help for more information.\n";
      ctx.exit_code = kExitUsage;
      return;
    }
    const std::string manifest_file =
        merge_manifest->empty() ? (std::filesystem::path(*merge_dir) / "manifest.jsonl").string()
                                : *merge_manifest;
    const std::string out = merge_out->empty() ? *merge_dir : *merge_out;
    Guarded(ctx, [&ctx, manifest_file, out, missing, require_cleared] {
      return Merge(ctx, manifest_file, out, *missing, *require_cleared);
    })();
  });
}

}  // namespace binpick::control::internal

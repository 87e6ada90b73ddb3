#include "campaign.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/numbers.hpp>
#include <binpick/hw/picture.hpp>

#include "json_numbers.hpp"

namespace binpick::control::internal {

namespace {

std::string Mm(double v) { return FormatNumber(v); }

std::string Text(const nlohmann::json& object, const char* key, const std::string& where) {
  if (!object.contains(key)) throw Error(where + ": " + key + " is missing");
  const nlohmann::json& v = object[key];
  if (!v.is_string()) throw Error(where + ": " + key + ": expected text, got " + v.dump());
  return v.get<std::string>();
}

double Number(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : 0.0;
}

std::string Fixed(double v, int digits) {
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", digits, v);
  return text;
}

std::string Percent(double fraction) { return Fixed(100.0 * fraction, 1); }

}  // namespace

std::string CampaignJob::Id() const {
  std::string id = kind + "-" + std::filesystem::path(config).stem().string() + "-";
  id += OwnSize() ? "d" + Mm(diameter_mm) + "x" + Mm(length_mm) : std::string("dcfg");
  if (bore_clearance_mm > 0) id += "c" + Mm(bore_clearance_mm);
  id += "-p" + std::to_string(pellets) + "-l" + std::to_string(layers);
  if (kind == "eval-perception") id += "-n" + std::to_string(scenes);
  return id + "-s" + std::to_string(seed);
}

std::string CampaignJob::Variant() const {
  std::string v = kind + ", ";
  v += OwnSize() ? Mm(diameter_mm) + " x " + Mm(length_mm) + " mm" : std::string("config's size");
  if (bore_clearance_mm > 0) v += ", bore +" + Mm(bore_clearance_mm) + " mm";
  v += ", " + std::to_string(pellets) + " pellets, " + std::to_string(layers) + " layers";
  if (kind == "eval-perception") v += ", " + std::to_string(scenes) + " scenes";
  v += ", " + std::filesystem::path(config).filename().string();
  if (!twin_truth.empty())
    v += " (twin " + std::filesystem::path(twin_truth).filename().string() + ")";
  return v;
}

std::pair<double, double> ParseSize(const std::string& text) {
  const std::size_t x = text.find('x');
  if (x == std::string::npos)
    throw Error("pellet size '" + text + "': expected DIAMETERxLENGTH in mm, such as 12x14");
  const double d = OrThrow(ParseReal(text.substr(0, x)), "pellet size '" + text + "': diameter");
  const double l = OrThrow(ParseReal(text.substr(x + 1)), "pellet size '" + text + "': length");
  if (!(d >= 2 && d <= 50) || !(l >= 2 && l <= 80))
    throw Error("pellet size '" + text + "': the diameter 2 to 50 mm, the length 2 to 80 mm");
  return {d, l};
}

CampaignSpec::Size ParseSizeSpec(const std::string& text) {
  const std::size_t plus = text.find('+');
  CampaignSpec::Size size;
  std::tie(size.diameter_mm, size.length_mm) = ParseSize(text.substr(0, plus));
  if (plus != std::string::npos) {
    size.bore_clearance_mm = OrThrow(ParseReal(text.substr(plus + 1)),
                                     "pellet size '" + text + "': the bore's clearance");
    if (!(size.bore_clearance_mm >= 0.2 && size.bore_clearance_mm <= 5))
      throw Error("pellet size '" + text + "': the bore's clearance 0.2 to 5 mm");
  }
  return size;
}

std::vector<CampaignJob> PlanCampaign(const CampaignSpec& s) {
  if (s.kind != "clear" && s.kind != "eval-perception")
    throw Error("campaign: kind '" + s.kind + "': clear or eval-perception");
  if (s.last_seed < s.first_seed) throw Error("campaign: the last seed is below the first");
  if (s.last_seed > static_cast<std::uint64_t>(INT64_MAX))
    throw Error("campaign: seeds above " + std::to_string(INT64_MAX));
  if (s.last_seed - s.first_seed >= 100000) throw Error("campaign: more than 100000 seeds");
  if (s.pellets.empty()) throw Error("campaign: no pellet count");
  std::vector<CampaignSpec::Size> sizes = s.sizes_mm;
  if (sizes.empty()) sizes.push_back({});
  if (s.configs.empty()) throw Error("campaign: no configuration");
  std::set<std::string> stems;
  for (const std::string& c : s.configs)
    if (!stems.insert(std::filesystem::path(c).stem().string()).second)
      throw Error("campaign: two configurations named " + std::filesystem::path(c).stem().string() +
                  " (the file's name goes into each job's id)");
  const std::string truth =
      s.twin_truth.empty() ? ""
                           : std::filesystem::absolute(s.twin_truth).lexically_normal().string();
  const std::filesystem::path results = std::filesystem::absolute(s.results).lexically_normal();
  std::vector<CampaignJob> jobs;
  std::set<std::string> ids;
  for (const std::string& config_file : s.configs) {
    const std::string config = std::filesystem::absolute(config_file).lexically_normal().string();
    for (const CampaignSpec::Size& size : sizes) {
      for (const int n : s.pellets) {
        for (std::uint64_t seed = s.first_seed; seed <= s.last_seed; ++seed) {
          CampaignJob j;
          j.index = static_cast<int>(jobs.size());
          j.kind = s.kind;
          j.seed = seed;
          j.pellets = n;
          j.layers = s.layers;
          j.scenes = s.scenes;
          j.diameter_mm = size.diameter_mm;
          j.length_mm = size.length_mm;
          j.bore_clearance_mm = size.bore_clearance_mm;
          j.config = config;
          j.twin_truth = truth;
          j.folder = results / j.Id();
          if (!ids.insert(j.Id()).second)
            throw Error("campaign: two jobs would be " + j.Id() +
                        " (a pellet count or a size given twice?)");
          jobs.push_back(std::move(j));
        }
      }
    }
  }
  return jobs;
}

std::string JobLine(const CampaignJob& j) {
  nlohmann::json line = {{"index", j.index},
                         {"id", j.Id()},
                         {"kind", j.kind},
                         {"seed", j.seed},
                         {"pellets", j.pellets},
                         {"layers", j.layers},
                         {"scenes", j.scenes},
                         {"pellet_diameter_mm", j.diameter_mm},
                         {"pellet_length_mm", j.length_mm},
                         {"bore_clearance_mm", j.bore_clearance_mm},
                         {"config", j.config},
                         {"twin_truth", j.twin_truth},
                         {"folder", j.folder.string()}};
  return line.dump();
}

std::vector<CampaignJob> ParseManifest(const std::string& text, const std::string& file) {
  std::vector<CampaignJob> jobs;
  std::set<std::string> ids;
  std::istringstream in(text);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = file + ":" + std::to_string(number);
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object()) throw Error(where + ": not a JSON object");
    CampaignJob job;
    job.index = static_cast<int>(JsonInteger(j, "index", 0, 10000000, where));
    if (job.index != static_cast<int>(jobs.size()))
      throw Error(where + ": index " + std::to_string(job.index) + " where " +
                  std::to_string(jobs.size()) + " belongs (0, 1, 2 ... in order)");
    job.kind = Text(j, "kind", where);
    if (job.kind != "clear" && job.kind != "eval-perception")
      throw Error(where + ": kind '" + job.kind + "': clear or eval-perception");
    job.seed = static_cast<std::uint64_t>(JsonInteger(j, "seed", 0, INT64_MAX, where));
    job.pellets = static_cast<int>(JsonInteger(j, "pellets", 1, 1000, where));
    job.layers = static_cast<int>(JsonInteger(j, "layers", 1, 3, where));
    job.scenes = static_cast<int>(JsonInteger(j, "scenes", 1, 1000, where));
    job.diameter_mm = JsonReal(j, "pellet_diameter_mm", 0, 50, where);
    job.length_mm = JsonReal(j, "pellet_length_mm", 0, 80, where);
    if ((job.diameter_mm > 0) != (job.length_mm > 0))
      throw Error(where + ": pellet_diameter_mm and pellet_length_mm: both 0 or both a size");
    if (j.contains("bore_clearance_mm")) {
      job.bore_clearance_mm = JsonReal(j, "bore_clearance_mm", 0, 5, where);
      if (job.bore_clearance_mm > 0 && job.bore_clearance_mm < 0.2)
        throw Error(where + ": bore_clearance_mm: 0 (the configuration's) or 0.2 to 5 mm");
    }
    if (job.bore_clearance_mm > 0 && !(job.diameter_mm > 0))
      throw Error(where + ": bore_clearance_mm needs the job's own pellet size");
    job.config = Text(j, "config", where);
    job.twin_truth = Text(j, "twin_truth", where);
    job.folder = Text(j, "folder", where);
    if (job.config.empty() || job.folder.empty())
      throw Error(where + ": config and folder must not be empty");
    const std::string id = Text(j, "id", where);
    if (id != job.Id())
      throw Error(where + ": id '" + id + "' is not the job's (" + job.Id() + ")");
    if (!ids.insert(id).second) throw Error(where + ": id '" + id + "' twice");
    jobs.push_back(std::move(job));
  }
  if (jobs.empty()) throw Error(file + ": no jobs");
  return jobs;
}

std::vector<CampaignJob> ReadManifest(const std::filesystem::path& file) {
  return ParseManifest(hw::ReadRegularFile(file, 256u << 20), file.string());
}

nlohmann::json ReadResult(const CampaignJob& job) {
  const std::filesystem::path file = job.folder / "result.json";
  std::error_code e;
  if (!std::filesystem::is_regular_file(file, e)) return nullptr;
  try {
    nlohmann::json j = nlohmann::json::parse(hw::ReadRegularFile(file, 64u << 20));
    if (!j.is_object() || !j.contains("status") || !j["status"].is_string() ||
        !j.contains("index") || !j["index"].is_number_integer() ||
        j["index"].get<std::int64_t>() != job.index)
      return nullptr;
    // A done job carries its report; one that does not is as good as failed.
    if (j["status"] == "done" && !(j.contains("report") && j["report"].is_object())) {
      j["status"] = "failed";
      j["error"] = "result.json says done but has no report";
    }
    return j;
  } catch (const std::exception&) {
    return nullptr;  // unreadable: as good as missing (written whole, so only by another hand)
  }
}

std::pair<double, double> Wilson95(int k, int n) {
  if (n <= 0) return {0.0, 1.0};
  const double z = 1.959964;
  const double p = static_cast<double>(k) / n;
  const double d = 1 + z * z / n;
  const double centre = (p + z * z / (2.0 * n)) / d;
  const double half = z * std::sqrt(p * (1 - p) / n + z * z / (4.0 * n * n)) / d;
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

namespace {

struct Variant {
  std::string name;
  std::string kind;
  int jobs = 0, done = 0, missing = 0, failed = 0;
  // clear
  int cleared = 0, pellets = 0, in_collector = 0, lost = 0, collisions = 0, attempts = 0, picks = 0;
  int jams = 0, jams_recovered = 0;
  std::vector<double> cycle_s, wall_s;
  // eval-perception
  std::vector<double> recall, precision, position_mm, axis_deg;
};

double Mean(const std::vector<double>& v) {
  if (v.empty()) return 0.0;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// Half the width of a normal 95 % interval of the mean (0 for fewer than two values).
double Half95(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  const double m = Mean(v);
  double ss = 0;
  for (double x : v) ss += (x - m) * (x - m);
  return 1.959964 * std::sqrt(ss / static_cast<double>(v.size() - 1)) /
         std::sqrt(static_cast<double>(v.size()));
}

nlohmann::json Interval(std::pair<double, double> ci) { return {ci.first, ci.second}; }

}  // namespace

CampaignTable MergeCampaign(const std::vector<CampaignJob>& jobs,
                            const std::vector<nlohmann::json>& results) {
  if (results.size() != jobs.size()) throw Error("internal: a result for every job");
  CampaignTable t;
  std::vector<std::string> order;
  std::map<std::string, Variant> variants;
  nlohmann::json rows = nlohmann::json::array();
  std::ostringstream jobs_md;
  jobs_md << "| job | variant | seed | status | cleared | in collector | lost | collisions | "
             "grasp success | jams (recovered) | cycle s | recall | precision | wall s |\n"
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const CampaignJob& job = jobs[i];
    const nlohmann::json& r = results[i];
    const std::string name = job.Variant();
    if (!variants.count(name)) order.push_back(name);
    Variant& v = variants[name];
    v.name = name;
    v.kind = job.kind;
    ++v.jobs;
    nlohmann::json row = {
        {"index", job.index}, {"id", job.Id()}, {"variant", name}, {"seed", job.seed}};
    std::string status;
    if (r.is_null()) {
      status = "missing";
      ++v.missing;
      t.missing.push_back(job.index);
    } else if (r.value("status", "") != "done") {
      status = "failed";
      ++v.failed;
      t.failed.push_back(job.index);
      row["error"] = r.value("error", "");
    } else {
      status = "done";
      ++v.done;
    }
    row["status"] = status;
    const double wall = r.is_null() ? 0.0 : Number(r, "wall_time_s");
    std::string cells = "| | | | | | | | | ";
    if (status == "done" && job.kind == "clear") {
      const nlohmann::json& rep = r["report"];
      const bool ok = rep.value("success", false);
      const int initial = rep.value("pellets_initial", 0);
      const int collector = rep.value("pellets_in_collector", 0);
      const int lost = rep.value("pellets_lost", 0);
      const int collisions = rep.value("collisions", 0);
      const int attempts = rep.value("attempts", 0);
      const int picks = rep.value("picks", 0);
      const double cycle = Number(rep, "cycle_time_s_mean");
      const int jams = rep.value("jams", 0);
      const int recovered = rep.value("jams_recovered", 0);
      v.jams += jams;
      v.jams_recovered += recovered;
      v.cleared += ok;
      v.pellets += initial;
      v.in_collector += collector;
      v.lost += lost;
      v.collisions += collisions;
      v.attempts += attempts;
      v.picks += picks;
      if (cycle > 0) v.cycle_s.push_back(cycle);
      v.wall_s.push_back(wall);
      row.update({{"cleared", ok},
                  {"pellets", initial},
                  {"in_collector", collector},
                  {"lost", lost},
                  {"collisions", collisions},
                  {"attempts", attempts},
                  {"picks", picks},
                  {"jams", jams},
                  {"jams_recovered", recovered},
                  {"cycle_time_s_mean", cycle},
                  {"wall_time_s", wall}});
      cells = "| " + std::string(ok ? "yes" : "**no**") + " | " + std::to_string(collector) + "/" +
              std::to_string(initial) + " | " + std::to_string(lost) + " | " +
              std::to_string(collisions) + " | " +
              (attempts > 0 ? Percent(static_cast<double>(picks) / attempts) + " %" : "-") + " | " +
              std::to_string(jams) + " (" + std::to_string(recovered) + ") | " + Fixed(cycle, 2) +
              " | | ";
    } else if (status == "done") {
      const nlohmann::json& rep = r["report"];
      const double recall = Number(rep, "recall");
      const double precision = Number(rep, "precision");
      v.recall.push_back(recall);
      v.precision.push_back(precision);
      if (rep.contains("position_error_mm"))
        v.position_mm.push_back(Number(rep["position_error_mm"], "median"));
      if (rep.contains("axis_error_deg"))
        v.axis_deg.push_back(Number(rep["axis_error_deg"], "median"));
      v.wall_s.push_back(wall);
      row.update({{"recall", recall}, {"precision", precision}, {"wall_time_s", wall}});
      cells = "| | | | | | | | " + Percent(recall) + " % | " + Percent(precision) + " % ";
    }
    rows.push_back(row);
    jobs_md << "| " << job.index << " | " << name << " | " << job.seed << " | " << status << " "
            << cells << "| " << (wall > 0 ? Fixed(wall, 1) : "") << " |\n";
  }

  nlohmann::json variants_json = nlohmann::json::array();
  std::ostringstream var_md;
  var_md
      << "| variant | jobs | done | missing | failed | cleared | clearance (95 % CI) | lost | "
         "collisions | grasp success (95 % CI) | jams (recovered) | cycle s (95 % CI) | recall | "
         "precision | wall s mean |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  Variant total;
  total.name = "all";
  for (const std::string& name : order) {
    const Variant& v = variants[name];
    nlohmann::json vj = {{"variant", name},
                         {"kind", v.kind},
                         {"jobs", v.jobs},
                         {"done", v.done},
                         {"missing", v.missing},
                         {"failed", v.failed},
                         {"wall_time_s_mean", Mean(v.wall_s)}};
    std::string cells;
    if (v.kind == "clear") {
      const auto clear_ci = Wilson95(v.cleared, v.done);
      const auto grasp_ci = Wilson95(v.picks, v.attempts);
      const double clearance = v.done ? static_cast<double>(v.cleared) / v.done : 0.0;
      const double grasp = v.attempts ? static_cast<double>(v.picks) / v.attempts : 0.0;
      vj.update({{"cleared", v.cleared},
                 {"clearance", clearance},
                 {"clearance_ci95", Interval(clear_ci)},
                 {"pellets", v.pellets},
                 {"in_collector", v.in_collector},
                 {"lost", v.lost},
                 {"collisions", v.collisions},
                 {"attempts", v.attempts},
                 {"picks", v.picks},
                 {"grasp_success", grasp},
                 {"grasp_success_ci95", Interval(grasp_ci)},
                 {"jams", v.jams},
                 {"jams_recovered", v.jams_recovered},
                 {"cycle_time_s_mean", Mean(v.cycle_s)},
                 {"cycle_time_s_ci95_half", Half95(v.cycle_s)}});
      cells = std::to_string(v.cleared) + " | " + Percent(clearance) + " % (" +
              Percent(clear_ci.first) + " to " + Percent(clear_ci.second) + ") | " +
              std::to_string(v.lost) + " | " + std::to_string(v.collisions) + " | " +
              Percent(grasp) + " % (" + Percent(grasp_ci.first) + " to " +
              Percent(grasp_ci.second) + ") | " + std::to_string(v.jams) + " (" +
              std::to_string(v.jams_recovered) + ") | " + Fixed(Mean(v.cycle_s), 2) + " +- " +
              Fixed(Half95(v.cycle_s), 2) + " | | ";
      total.cleared += v.cleared;
      total.lost += v.lost;
      total.collisions += v.collisions;
      total.attempts += v.attempts;
      total.picks += v.picks;
      total.jams += v.jams;
      total.jams_recovered += v.jams_recovered;
      total.pellets += v.pellets;
      total.in_collector += v.in_collector;
      total.cycle_s.insert(total.cycle_s.end(), v.cycle_s.begin(), v.cycle_s.end());
    } else {
      vj.update({{"recall_mean", Mean(v.recall)},
                 {"recall_ci95_half", Half95(v.recall)},
                 {"precision_mean", Mean(v.precision)},
                 {"position_error_mm_median_mean", Mean(v.position_mm)},
                 {"axis_error_deg_median_mean", Mean(v.axis_deg)}});
      cells = " | | | | | | | " + Percent(Mean(v.recall)) + " % | " + Percent(Mean(v.precision)) +
              " % ";
    }
    variants_json.push_back(vj);
    var_md << "| " << name << " | " << v.jobs << " | " << v.done << " | " << v.missing << " | "
           << v.failed << " | " << cells << "| " << Fixed(Mean(v.wall_s), 1) << " |\n";
    total.jobs += v.jobs;
    total.done += v.done;
    total.missing += v.missing;
    total.failed += v.failed;
    total.wall_s.insert(total.wall_s.end(), v.wall_s.begin(), v.wall_s.end());
  }
  const int clear_done = [&] {
    int n = 0;
    for (const std::string& name : order)
      if (variants[name].kind == "clear") n += variants[name].done;
    return n;
  }();
  t.json = {
      {"jobs", rows},
      {"variants", variants_json},
      {"totals",
       {{"jobs", total.jobs},
        {"done", total.done},
        {"missing", total.missing},
        {"failed", total.failed},
        {"boats_cleared", total.cleared},
        {"boats", clear_done},
        {"pellets", total.pellets},
        {"in_collector", total.in_collector},
        {"lost", total.lost},
        {"collisions", total.collisions},
        {"grasp_success", total.attempts ? static_cast<double>(total.picks) / total.attempts : 0.0},
        {"jams", total.jams},
        {"jams_recovered", total.jams_recovered},
        {"cycle_time_s_mean", Mean(total.cycle_s)},
        {"wall_time_s_sum",
         [&] {
           double s = 0;
           for (double w : total.wall_s) s += w;
           return s;
         }()}}},
      {"missing", t.missing},
      {"failed", t.failed}};
  std::ostringstream md;
  md << "# Campaign\n\n"
     << total.jobs << " jobs: " << total.done << " done, " << total.missing << " missing, "
     << total.failed << " failed";
  if (clear_done > 0) {
    md << "; " << total.cleared << " of " << clear_done << " boats cleared, " << total.lost
       << " pellets lost, " << total.collisions << " collisions, grasp success "
       << Percent(total.attempts ? static_cast<double>(total.picks) / total.attempts : 0.0)
       << " %, " << total.jams << " jams (" << total.jams_recovered << " recovered), mean cycle "
       << Fixed(Mean(total.cycle_s), 2) << " s a pellet (simulated)";
  }
  md << ".\n\n";
  const auto list = [](const std::vector<int>& v) {
    std::string s;
    for (int i : v) s += (s.empty() ? "" : ",") + std::to_string(i);
    return s;
  };
  if (!t.missing.empty()) md << "Missing (no result): " << list(t.missing) << "\n\n";
  if (!t.failed.empty()) md << "Failed (the command failed): " << list(t.failed) << "\n\n";
  md << "## Variants\n\n" << var_md.str() << "\n## Jobs\n\n" << jobs_md.str();
  t.markdown = md.str();
  return t;
}

// ---- The chart ---------------------------------------------------------------------------------

namespace {

// 3 x 5 digits (and '.', '%', '-'), one row a nibble's three low bits, left to right.
constexpr std::array<std::array<std::uint8_t, 5>, 13> kGlyphs = {{
    {7, 5, 5, 5, 7},  // 0
    {2, 6, 2, 2, 7},  // 1
    {7, 1, 7, 4, 7},  // 2
    {7, 1, 7, 1, 7},  // 3
    {5, 5, 7, 1, 1},  // 4
    {7, 4, 7, 1, 7},  // 5
    {7, 4, 7, 5, 7},  // 6
    {7, 1, 1, 1, 1},  // 7
    {7, 5, 7, 5, 7},  // 8
    {7, 5, 7, 1, 7},  // 9
    {0, 0, 0, 0, 2},  // .
    {5, 1, 2, 4, 5},  // %
    {0, 0, 7, 0, 0},  // -
}};

void Label(hw::RgbPicture& p, int x, int y, const std::string& text, int scale, hw::Rgb c) {
  for (const char ch : text) {
    int g = -1;
    if (ch >= '0' && ch <= '9') g = ch - '0';
    if (ch == '.') g = 10;
    if (ch == '%') g = 11;
    if (ch == '-') g = 12;
    if (g >= 0) {
      for (int row = 0; row < 5; ++row)
        for (int col = 0; col < 3; ++col)
          if (kGlyphs[static_cast<std::size_t>(g)][static_cast<std::size_t>(row)] & (4 >> col))
            for (int dy = 0; dy < scale; ++dy)
              for (int dx = 0; dx < scale; ++dx)
                p.Set(x + col * scale + dx, y + row * scale + dy, c);
    }
    x += 4 * scale;
  }
}

void Bar(hw::RgbPicture& p, int x, int width, int base_y, int top_y, hw::Rgb c) {
  for (int y = std::min(top_y, base_y); y <= base_y; ++y)
    for (int dx = 0; dx < width; ++dx) p.Set(x + dx, y, c);
}

}  // namespace

void WriteCampaignChart(const CampaignTable& table, const std::filesystem::path& file) {
  const nlohmann::json& variants = table.json.at("variants");
  const int n = std::max<int>(1, static_cast<int>(variants.size()));
  const int group = 150;
  const int width = 60 + n * group;
  const int height = 360;
  const int base = 300;
  const int top = 40;
  hw::RgbPicture p(width, height, {255, 255, 255});
  const hw::Rgb axis{60, 60, 60};
  const hw::Rgb grid{220, 220, 220};
  // 0, 25, 50, 75, 100 % lines, labelled.
  for (int k = 0; k <= 4; ++k) {
    const int y = base - k * (base - top) / 4;
    p.Line(40, y, width - 10, y, grid);
    Label(p, 4, y - 5, std::to_string(25 * k), 2, axis);
  }
  p.Line(40, base, width - 10, base, axis);
  double max_cycle = 1.0;
  for (const nlohmann::json& v : variants)
    max_cycle = std::max(max_cycle, v.value("cycle_time_s_mean", 0.0));
  const hw::Rgb clearance_c{46, 125, 50}, grasp_c{21, 101, 192}, cycle_c{239, 108, 0},
      recall_c{106, 27, 154};
  int g = 0;
  for (const nlohmann::json& v : variants) {
    const int x0 = 60 + g * group;
    const auto frac_y = [&](double f) {
      return base - static_cast<int>(std::lround(std::clamp(f, 0.0, 1.0) * (base - top)));
    };
    const auto whisker = [&](int x, const nlohmann::json& ci) {
      if (!ci.is_array() || ci.size() != 2) return;
      const int y0 = frac_y(ci[0].get<double>());
      const int y1 = frac_y(ci[1].get<double>());
      p.Line(x, y0, x, y1, axis);
      p.Line(x - 4, y0, x + 4, y0, axis);
      p.Line(x - 4, y1, x + 4, y1, axis);
    };
    if (v.value("kind", "") == "clear") {
      const double c = v.value("clearance", 0.0);
      const double s = v.value("grasp_success", 0.0);
      const double cyc = v.value("cycle_time_s_mean", 0.0);
      Bar(p, x0, 36, base, frac_y(c), clearance_c);
      whisker(x0 + 18, v["clearance_ci95"]);
      Label(p, x0, frac_y(c) - 14, Fixed(100 * c, 0) + "%", 2, clearance_c);
      Bar(p, x0 + 42, 36, base, frac_y(s), grasp_c);
      whisker(x0 + 60, v["grasp_success_ci95"]);
      Label(p, x0 + 42, frac_y(s) - 14, Fixed(100 * s, 1), 2, grasp_c);
      const int cy = frac_y(cyc / max_cycle);
      Bar(p, x0 + 84, 36, base, cy, cycle_c);
      Label(p, x0 + 84, cy - 14, Fixed(cyc, 1), 2, cycle_c);
    } else {
      const double r = v.value("recall_mean", 0.0);
      const double pr = v.value("precision_mean", 0.0);
      Bar(p, x0, 36, base, frac_y(r), recall_c);
      Label(p, x0, frac_y(r) - 14, Fixed(100 * r, 1), 2, recall_c);
      Bar(p, x0 + 42, 36, base, frac_y(pr), grasp_c);
      Label(p, x0 + 42, frac_y(pr) - 14, Fixed(100 * pr, 1), 2, grasp_c);
    }
    // The variant's number under its group (its row in the Markdown table, from 1).
    Label(p, x0 + 48, base + 12, std::to_string(g + 1), 3, axis);
    ++g;
  }
  // Legend swatches at the bottom, in the order of the bars.
  int lx = 60;
  for (const hw::Rgb c : {clearance_c, grasp_c, cycle_c, recall_c}) {
    Bar(p, lx, 24, height - 12, height - 24, c);
    lx += 40;
  }
  p.Write(file);
}

void WriteBoatsChart(const CampaignTable& table, const std::filesystem::path& file) {
  std::vector<const nlohmann::json*> boats;
  for (const nlohmann::json& row : table.json.at("jobs"))
    if (row.contains("cycle_time_s_mean") && boats.size() < 2000) boats.push_back(&row);
  const int n = std::max<int>(1, static_cast<int>(boats.size()));
  const int step = std::clamp(900 / n, 8, 40);
  const int bar = std::max(4, step * 3 / 4);
  const int width = 80 + n * step;
  const int height = 420;
  // Two panels: the cycle time (top), the attempts per pellet (bottom).
  const int cycle_base = 190, cycle_top = 30, attempt_base = 380, attempt_top = 230;
  hw::RgbPicture p(width, height, {255, 255, 255});
  const hw::Rgb axis{60, 60, 60}, grid{220, 220, 220}, cycle_c{239, 108, 0},
      attempts_c{21, 101, 192}, failed_c{198, 40, 40};
  double max_cycle = 1.0, max_attempts = 1.0;
  for (const nlohmann::json* b : boats) {
    max_cycle = std::max(max_cycle, b->value("cycle_time_s_mean", 0.0));
    const int pellets = std::max(1, b->value("pellets", 1));
    max_attempts = std::max(max_attempts, static_cast<double>(b->value("attempts", 0)) / pellets);
  }
  max_cycle = std::ceil(max_cycle);
  max_attempts = std::ceil(max_attempts * 2) / 2;
  const auto panel = [&](int base, int top, double max, int digits) {
    for (int k = 0; k <= 4; ++k) {
      const int y = base - k * (base - top) / 4;
      p.Line(50, y, width - 10, y, k == 0 ? axis : grid);
      Label(p, 2, y - 5, Fixed(max * k / 4, digits), 2, axis);
    }
  };
  panel(cycle_base, cycle_top, max_cycle, 1);
  panel(attempt_base, attempt_top, max_attempts, 2);
  for (int i = 0; i < static_cast<int>(boats.size()); ++i) {
    const nlohmann::json& b = *boats[static_cast<std::size_t>(i)];
    const int x = 60 + i * step;
    const double cycle = b.value("cycle_time_s_mean", 0.0);
    const int pellets = std::max(1, b.value("pellets", 1));
    const double attempts = static_cast<double>(b.value("attempts", 0)) / pellets;
    const int cy =
        cycle_base - static_cast<int>(std::lround(std::clamp(cycle / max_cycle, 0.0, 1.0) *
                                                  (cycle_base - cycle_top)));
    const int ay =
        attempt_base - static_cast<int>(std::lround(std::clamp(attempts / max_attempts, 0.0, 1.0) *
                                                    (attempt_base - attempt_top)));
    Bar(p, x, bar, cycle_base, cy, cycle_c);
    Bar(p, x, bar, attempt_base, ay, attempts_c);
    if (!b.value("cleared", false)) Bar(p, x, bar, cycle_base + 14, cycle_base + 6, failed_c);
    if (n <= 30) Label(p, x, attempt_base + 10, std::to_string(b.value("seed", 0)), 1, axis);
  }
  p.Write(file);
}

}  // namespace binpick::control::internal

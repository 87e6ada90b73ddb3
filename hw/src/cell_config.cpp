#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <utility>

#include <yaml-cpp/yaml.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>

#ifndef BINPICK_DEFAULT_CONFIG
#define BINPICK_DEFAULT_CONFIG "scenes/cell.yaml"
#endif

namespace binpick::hw {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string Number(double v) {
  char text[64];
  std::snprintf(text, sizeof text, "%.10g", v);
  return text;
}

/// An allowed interval of a value, in the file's units.
struct Range {
  double lo = -kInf;
  double hi = kInf;
  bool lo_open = false;
  bool hi_open = false;

  bool Contains(double v) const {
    return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
  std::string Describe() const {
    if (hi == kInf) return std::string(lo_open ? "> " : ">= ") + Number(lo);
    if (lo == -kInf) return std::string(hi_open ? "< " : "<= ") + Number(hi);
    return std::string("in ") + (lo_open ? "(" : "[") + Number(lo) + ", " + Number(hi) +
           (hi_open ? ")" : "]");
  }
};

Range Positive(double hi = kInf) { return {0.0, hi, true, false}; }
Range NonNegative(double hi = kInf) { return {0.0, hi, false, false}; }
Range Between(double lo, double hi) { return {lo, hi, false, false}; }

std::size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

bool IsIpv4(const std::string& text) {
  int parts = 0;
  std::size_t i = 0;
  while (i <= text.size()) {
    const std::size_t dot = std::min(text.find('.', i), text.size());
    const std::string part = text.substr(i, dot - i);
    if (part.empty() || part.size() > 3 ||
        !std::all_of(part.begin(), part.end(), [](char c) { return c >= '0' && c <= '9'; }) ||
        std::stoi(part) > 255) {
      return false;
    }
    ++parts;
    i = dot + 1;
  }
  return parts == 4;
}

int LineOf(const YAML::Node& node) { return node.Mark().line + 1; }

/// Collects problems as "file:line: key: what".
class Problems {
 public:
  explicit Problems(std::string file) : file_(std::move(file)) {}

  void Add(int line, const std::string& key, const std::string& what) {
    std::string text = file_ + ":" + (line > 0 ? std::to_string(line) : "?") + ": ";
    if (!key.empty()) text += key + ": ";
    list_.push_back({line, text + what});
  }
  // A problem found by relating values: reported at the first of `keys` that the file gives.
  void AddAtFirstGiven(std::initializer_list<const char*> keys, const std::string& what) {
    for (const char* key : keys) {
      if (const auto found = lines_.find(key); found != lines_.end()) {
        Add(found->second, key, what);
        return;
      }
    }
    Add(0, keys.size() ? *keys.begin() : "", what);
  }
  void Remember(const std::string& key, int line) { lines_[key] = line; }
  void MarkBad(const std::string& key) { bad_.insert(key); }
  // True when the key was given and neither it nor a part of it had a problem: cross-checks
  // look only at values that were read.
  bool Has(const std::string& key) const { return lines_.count(key) > 0 && !IsBad(key); }
  // True when the key, or a part of it, had a problem.
  bool IsBad(const std::string& key) const {
    for (const std::string& bad : bad_) {
      if (bad.compare(0, key.size(), key) == 0 &&
          (bad.size() == key.size() || bad[key.size()] == '.' || bad[key.size()] == '[')) {
        return true;
      }
    }
    return false;
  }

  bool Empty() const { return list_.empty(); }
  // The problems in file order (those without a line last), for a person to work down.
  std::vector<std::string> Sorted() const {
    std::vector<std::pair<int, std::string>> sorted = list_;
    std::stable_sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) {
      return (a.first > 0 ? a.first : INT_MAX) < (b.first > 0 ? b.first : INT_MAX);
    });
    std::vector<std::string> out;
    for (auto& entry : sorted) out.push_back(std::move(entry.second));
    return out;
  }

 private:
  std::string file_;
  std::map<std::string, int> lines_;
  std::set<std::string> bad_;
  std::vector<std::pair<int, std::string>> list_;  // line (0 = none), message
};

/// One map of the YAML document. Getters read a key if present, convert and check it, store it
/// in SI and report problems; absent optional keys leave the default in place. Finish() reports
/// the keys that no getter asked for.
class Section {
 public:
  Section(Problems& problems, YAML::Node node, std::string path, int line)
      : problems_(&problems), node_(std::move(node)), path_(std::move(path)), line_(line) {
    if (node_ && node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
      problems_->Add(LineOf(node_), path_, "expected a map of keys, got " + Describe(node_));
      problems_->MarkBad(path_);
      valid_ = false;
    }
    if (!node_ || !node_.IsDefined() || node_.IsNull()) valid_ = false;
  }

  bool Present() const { return valid_; }

  Section Map(const std::string& key, bool required = false) {
    YAML::Node child = Child(key, required);
    return Section(*problems_, child, Path(key), child ? KeyLine(key) : line_);
  }

  void Double(const std::string& key, double& out_si, double file_to_si, Range range,
              bool required = false) {
    double value = 0;
    const YAML::Node n = ReadNumber(key, value, required);
    if (n && CheckRange(n, key, value, range)) out_si = value * file_to_si;
  }

  void Int(const std::string& key, int& out, Range range, bool required = false) {
    YAML::Node n = Child(key, required);
    if (!n) return;
    int value = 0;
    if (!IsPlainScalar(n) || !YAML::convert<int>::decode(n, value)) {
      Bad(n, key, "expected a whole number, got " + Describe(n));
      return;
    }
    if (CheckRange(n, key, value, range)) out = value;
  }

  /// true or false (YAML's other spellings of a truth value, yes/no/on/off, are refused: a
  /// setting that switches the cell's behaviour is written one way).
  void Bool(const std::string& key, bool& out, bool required = false) {
    YAML::Node n = Child(key, required);
    if (!n) return;
    if (IsPlainScalar(n) && (n.Scalar() == "true" || n.Scalar() == "false")) {
      out = n.Scalar() == "true";
    } else if (n.IsScalar() && !IsPlainScalar(n)) {
      Bad(n, key, "expected true or false, got the quoted text " + Describe(n) + " (no quotes)");
    } else {
      Bad(n, key, "expected true or false, got " + Describe(n));
    }
  }

  void String(const std::string& key, std::string& out, bool required = false) {
    YAML::Node n = Child(key, required);
    if (!n) return;
    if (!n.IsScalar()) {
      Bad(n, key, "expected text, got " + Describe(n));
      return;
    }
    out = n.Scalar();
  }

  void Address(const std::string& key, std::string& out, bool allow_empty) {
    YAML::Node n = Child(key, false);
    if (!n) return;
    if (!n.IsScalar()) {
      Bad(n, key, "expected an IPv4 address, got " + Describe(n));
    } else if ((n.Scalar().empty() && allow_empty) || IsIpv4(n.Scalar())) {
      out = n.Scalar();
    } else {
      Bad(n, key, "expected an IPv4 address like 192.168.1.10, got '" + n.Scalar() + "'");
    }
  }

  template <class Enum>
  void Choice(const std::string& key, Enum& out,
              std::initializer_list<std::pair<const char*, Enum>> choices) {
    YAML::Node n = Child(key, false);
    if (!n) return;
    std::string allowed;
    for (const auto& [name, value] : choices) {
      allowed += (allowed.empty() ? "" : ", ") + std::string(name);
      if (n.IsScalar() && n.Scalar() == name) {
        out = value;
        return;
      }
    }
    Bad(n, key, "must be one of " + allowed + ", got " + Describe(n));
  }

  /// A sequence of exactly `count` numbers, each checked against range and scaled.
  template <std::size_t N>
  bool Numbers(const std::string& key, std::array<double, N>& out_si, double file_to_si,
               Range range, bool required = false) {
    YAML::Node n = Child(key, required);
    if (!n) return false;
    if (!n.IsSequence() || n.size() != N) {
      Bad(n, key, "expected a list of " + std::to_string(N) + " numbers, got " + Describe(n));
      return false;
    }
    std::array<double, N> values{};
    bool ok = true;
    for (std::size_t i = 0; i < N; ++i) {
      const YAML::Node item = n[i];
      const std::string item_key = key + "[" + std::to_string(i) + "]";
      if (!IsPlainScalar(item) || !YAML::convert<double>::decode(item, values[i]) ||
          !std::isfinite(values[i])) {
        Bad(item, item_key, "expected a number, got " + Describe(item));
        ok = false;
      } else if (!range.Contains(values[i])) {
        Bad(item, item_key, "must be " + range.Describe() + ", got " + Number(values[i]));
        ok = false;
      }
    }
    if (!ok) return false;
    for (std::size_t i = 0; i < N; ++i) out_si[i] = values[i] * file_to_si;
    return true;
  }

  void Vector3(const std::string& key, Eigen::Vector3d& out_si, double file_to_si,
               bool required = false) {
    std::array<double, 3> v{};
    if (Numbers(key, v, file_to_si, Range{}, required)) out_si = {v[0], v[1], v[2]};
  }

  /// {xyz_mm: [x, y, z], abc_deg: [a, b, c]} in KUKA's convention.
  void PoseValue(const std::string& key, Pose& out, bool required = false) {
    Section pose = Map(key, required);
    if (!pose.Present()) return;
    std::array<double, 3> xyz{};
    std::array<double, 3> abc{};
    const bool has_xyz = pose.Numbers("xyz_mm", xyz, 1.0, Range{}, true);
    const bool has_abc = pose.Numbers("abc_deg", abc, 1.0, Between(-360, 360), true);
    pose.Finish();
    if (has_xyz && has_abc) out = FromKuka({xyz[0], xyz[1], xyz[2], abc[0], abc[1], abc[2]});
  }

  template <class Rep, class Period>
  void Duration(const std::string& key, std::chrono::duration<Rep, Period>& out,
                double file_seconds, Range range, bool required = false) {
    double value = 0;
    const YAML::Node n = ReadNumber(key, value, required);
    if (!n || !CheckRange(n, key, value, range)) return;
    // Kept in whole ticks of Period: a finer value would be silently rounded (0.0001 s to 0 ms).
    const double ticks =
        value * file_seconds * static_cast<double>(Period::den) / static_cast<double>(Period::num);
    if (std::abs(ticks - std::round(ticks)) > 1e-6 * std::max(1.0, std::abs(ticks))) {
      const double tick_in_file =
          static_cast<double>(Period::num) / static_cast<double>(Period::den) / file_seconds;
      Bad(n, key, "must be a multiple of " + Number(tick_in_file) + ", got " + Number(value));
      return;
    }
    out = std::chrono::duration<Rep, Period>(static_cast<Rep>(std::llround(ticks)));
  }

  /// A record of values under any keys, each a number or text (what `binpick calibrate` writes:
  /// residuals, counts, dates). Checked for shape, not read.
  void Record(const std::string& key) {
    YAML::Node n = Child(key, false);
    if (!n) return;
    if (!n.IsMap()) {
      Bad(n, key, "expected a map of values, got " + Describe(n));
      return;
    }
    for (auto it = n.begin(); it != n.end(); ++it) {
      if (!it->first.IsScalar()) {
        Bad(it->first, key, "a key must be a plain name, got " + Describe(it->first));
      } else if (!it->second.IsScalar()) {
        Bad(it->second, key + "." + it->first.Scalar(),
            "expected a number or text, got " + Describe(it->second));
      }
    }
  }

  /// Reports keys that are not part of this section, and keys given twice.
  void Finish() {
    if (!valid_) return;
    std::map<std::string, int> seen;
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      const YAML::Node key_node = it->first;
      if (!key_node.IsScalar() || key_node.Scalar().empty()) {
        problems_->Add(LineOf(key_node), path_,
                       "a key must be a plain name, got " + Describe(key_node) + " as a key");
        continue;
      }
      const std::string key = key_node.Scalar();
      const auto [where, inserted] = seen.emplace(key, LineOf(key_node));
      if (!inserted) {
        problems_->Add(LineOf(key_node), Path(key),
                       "given twice (first at line " + std::to_string(where->second) + ")");
        continue;
      }
      if (known_.count(key)) continue;
      if (key == "<<") {
        problems_->Add(LineOf(key_node), Path(key),
                       "YAML merge keys are not supported: write the keys out");
        continue;
      }
      std::string what = "unknown key";
      std::string best;
      std::size_t best_distance = 3;
      for (const std::string& candidate : known_) {
        const std::size_t d = EditDistance(key, candidate);
        if (d < best_distance) {
          best_distance = d;
          best = candidate;
        }
      }
      if (!best.empty()) {
        what += " (did you mean '" + best + "'?)";
      } else {
        std::string list;
        for (const std::string& candidate : known_) list += (list.empty() ? "" : ", ") + candidate;
        what += " (known here: " + list + ")";
      }
      problems_->Add(LineOf(key_node), Path(key), what);
    }
  }

  std::string Path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

 private:
  static bool IsPlainScalar(const YAML::Node& n) {
    // A quoted scalar ("12") or one tagged !!str is text, even if it looks like a number.
    return n.IsScalar() && n.Tag() != "!" && n.Tag() != "tag:yaml.org,2002:str";
  }

  static std::string Describe(const YAML::Node& n) {
    if (!n || n.IsNull()) return "nothing";
    if (n.IsSequence()) return "a list of " + std::to_string(n.size());
    if (n.IsMap()) return "a map";
    return "'" + n.Scalar() + "'";
  }

  YAML::Node Child(const std::string& key, bool required) {
    known_.insert(key);
    // When the whole section is missing or malformed, its parent has reported that already.
    if (!valid_) return YAML::Node(YAML::NodeType::Undefined);
    const YAML::Node& map = node_;  // const: a lookup must not insert the key
    YAML::Node n = map[key];
    if (!n.IsDefined()) {
      if (required) {
        problems_->Add(line_, Path(key), "missing (required)");
        problems_->MarkBad(Path(key));
      }
      return YAML::Node(YAML::NodeType::Undefined);
    }
    problems_->Remember(Path(key), LineOf(n));
    if (n.IsNull()) {
      // yaml-cpp marks an empty value where the next token starts: name the key's own line.
      problems_->Add(KeyLine(key), Path(key), "has no value");
      problems_->MarkBad(Path(key));
      return YAML::Node(YAML::NodeType::Undefined);
    }
    return n;
  }

  int KeyLine(const std::string& key) const {
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      if (it->first.IsScalar() && it->first.Scalar() == key) return LineOf(it->first);
    }
    return line_;
  }

  // The value's node, or an undefined node when absent or not a number (reported).
  YAML::Node ReadNumber(const std::string& key, double& value, bool required) {
    YAML::Node n = Child(key, required);
    if (!n) return n;
    if (!IsPlainScalar(n) || !YAML::convert<double>::decode(n, value) || !std::isfinite(value)) {
      Bad(n, key, "expected a number, got " + Describe(n));
      return YAML::Node(YAML::NodeType::Undefined);
    }
    return n;
  }

  bool CheckRange(const YAML::Node& n, const std::string& key, double value, const Range& range) {
    if (range.Contains(value)) return true;
    Bad(n, key, "must be " + range.Describe() + ", got " + Number(value));
    return false;
  }

  void Bad(const YAML::Node& at, const std::string& key, const std::string& what) {
    problems_->Add(at ? LineOf(at) : line_, Path(key), what);
    problems_->MarkBad(Path(key));
  }

  Problems* problems_;
  YAML::Node node_;
  std::string path_;
  int line_;
  bool valid_ = true;
  std::set<std::string> known_;
};

constexpr double kMm = 1e-3;
constexpr double kDeg = kPi / 180.0;

void ReadRobot(Section s, RobotConfig& robot) {
  s.Choice("backend", robot.backend,
           {{"twin", RobotBackend::kTwin}, {"kuka", RobotBackend::kKuka}});
  std::array<double, kNumJoints> home{};
  if (s.Numbers("home_deg", home, kDeg, Between(-360, 360))) {
    for (int i = 0; i < kNumJoints; ++i) robot.home[i] = home[static_cast<std::size_t>(i)];
  }
  s.PoseValue("camera_home", robot.X_BaseTcp_camera_home, true);
  s.Duration("pose_history_s", robot.pose_history, 1.0, Between(1, 600));
  Section speeds = s.Map("speeds");
  speeds.Double("ptp_percent", robot.speeds.ptp_fraction, 0.01, Positive(100));
  speeds.Double("acceleration_percent", robot.speeds.acceleration_fraction, 0.01, Positive(100));
  speeds.Double("lin_mm_s", robot.speeds.lin_speed_mps, kMm, Positive(2000));
  speeds.Double("scan_mm_s", robot.speeds.scan_speed_mps, kMm, Positive(500));
  speeds.Double("approach_mm", robot.speeds.approach_m, kMm, Positive(300));
  speeds.Finish();
  Section kuka = s.Map("kuka");
  kuka.Address("listen_address", robot.kuka.listen_address, false);
  kuka.Int("port", robot.kuka.port, Between(0, 65535));  // 0: any free port (tests)
  kuka.Address("controller_address", robot.kuka.controller_address, false);
  kuka.Duration("cycle_ms", robot.kuka.cycle, 1e-3, Between(1, 100));
  kuka.Int("max_late_packets", robot.kuka.max_late_packets, Between(1, 1000));
  kuka.Duration("command_timeout_s", robot.kuka.command_timeout, 1.0, Positive(3600));
  kuka.Finish();
  s.Finish();
}

void ReadCamera(Section s, CameraConfig& camera) {
  s.Choice("backend", camera.backend,
           {{"twin", CameraBackend::kTwin}, {"basler", CameraBackend::kBasler}});
  s.Duration("exposure_us", camera.exposure, 1e-6, Between(10, 1e6));
  s.Double("gain_db", camera.gain_db, 1.0, Between(0, 48));
  s.Choice("trigger", camera.trigger,
           {{"software", TriggerMode::kSoftware}, {"line", TriggerMode::kLine}});
  Section in = s.Map("intrinsics");
  CameraIntrinsics& k = camera.intrinsics;
  in.Int("width_px", k.width_px, Between(1, 20000));
  in.Int("height_px", k.height_px, Between(1, 20000));
  in.Double("fx_px", k.fx_px, 1.0, Positive(1e6));
  in.Double("fy_px", k.fy_px, 1.0, Positive(1e6));
  in.Double("cx_px", k.cx_px, 1.0, Range{});
  in.Double("cy_px", k.cy_px, 1.0, Range{});
  in.Numbers("distortion", k.distortion, 1.0, Between(-100, 100));
  in.Finish();
  Section basler = s.Map("basler");
  basler.Address("address", camera.basler.address, true);
  basler.String("serial", camera.basler.serial);
  basler.Int("packet_size_bytes", camera.basler.packet_size_bytes, Between(576, 16000));
  basler.Int("inter_packet_delay_ticks", camera.basler.inter_packet_delay_ticks, Between(0, 1e9));
  basler.Duration("timeout_ms", camera.basler.timeout, 1e-3, Between(1, 60000));
  basler.String("line_trigger_source", camera.basler.line_trigger_source);
  basler.Int("buffers", camera.basler.buffers, Between(2, 64));
  basler.Int("frame_retries", camera.basler.frame_retries, Between(0, 10));
  basler.Finish();
  s.Finish();
}

void ReadScanner(Section s, ScannerConfig& scanner) {
  s.Choice("backend", scanner.backend,
           {{"twin", ScannerBackend::kTwin}, {"scancontrol", ScannerBackend::kScanControl}});
  s.String("model", scanner.model);
  s.Double("profile_rate_hz", scanner.profile_rate_hz, 1.0, Positive(10000));
  s.Int("points_per_profile", scanner.points_per_profile, Between(1, 4096));
  s.Duration("exposure_us", scanner.exposure, 1e-6, Between(1, 1e5));
  Section sc = s.Map("scancontrol");
  sc.Address("address", scanner.scancontrol.address, true);
  sc.String("serial", scanner.scancontrol.serial);
  sc.Finish();
  s.Finish();
}

void ReadCalibration(Section s, Calibration& c) {
  s.PoseValue("X_FlangeTcp", c.X_FlangeTcp, true);
  s.PoseValue("X_FlangeCamera", c.X_FlangeCamera, true);
  s.PoseValue("X_FlangeScanner", c.X_FlangeScanner, true);
  s.Duration("scanner_time_offset_ms", c.scanner_time_offset, 1e-3, Between(-1000, 1000));
  // What binpick calibrate measured when it wrote the values above.
  Section residuals = s.Map("residuals");
  for (const char* k : {"camera", "hand_eye", "scanner", "time_offset"}) residuals.Record(k);
  residuals.Finish();
  s.Finish();
}

void ReadGeometry(Section& root, CellConfig& cfg) {
  Section boat = root.Map("boat");
  boat.PoseValue("X_BaseBoat", cfg.boat.X_BaseBoat, true);
  boat.Double("interior_length_mm", cfg.boat.interior_length_m, kMm, Positive(2000));
  boat.Double("interior_width_mm", cfg.boat.interior_width_m, kMm, Positive(2000));
  boat.Double("wall_height_mm", cfg.boat.wall_height_m, kMm, Positive(500));
  boat.Double("wall_thickness_mm", cfg.boat.wall_thickness_m, kMm, Positive(50));
  boat.Finish();
  Section pellet = root.Map("pellet");
  pellet.Double("diameter_mm", cfg.pellet.diameter_m, kMm, Positive(200));
  pellet.Double("length_mm", cfg.pellet.length_m, kMm, Positive(200));
  pellet.Double("density_g_cm3", cfg.pellet.density_kg_m3, 1000.0, Positive(25));
  pellet.Finish();
  Section tube = root.Map("tube");
  tube.PoseValue("X_BaseTube", cfg.tube.X_BaseTube, true);
  tube.Double("inner_diameter_mm", cfg.tube.inner_diameter_m, kMm, Positive(200));
  tube.Double("length_mm", cfg.tube.length_m, kMm, Positive(2000));
  tube.Double("mouth_uncertainty_mm", cfg.tube.mouth_uncertainty_m, kMm, NonNegative(100));
  tube.Finish();
  Section gripper = root.Map("gripper");
  gripper.Double("cup_diameter_mm", cfg.gripper.cup_diameter_m, kMm, Positive(100));
  gripper.Double("rod_diameter_mm", cfg.gripper.rod_diameter_m, kMm, Positive(100));
  gripper.Finish();
  Section safety = root.Map("safety", true);
  safety.Vector3("workspace_min_mm", cfg.safety.workspace_min, kMm, true);
  safety.Vector3("workspace_max_mm", cfg.safety.workspace_max, kMm, true);
  safety.Finish();
}

// Checks that relate several values. A check runs only when none of its inputs had a problem
// of its own (a mistake gets one message, not a cascade), and reports at the first of its keys
// that the file gives (a value that is only a default has no line).
void CrossCheck(const CellConfig& cfg, Problems& p) {
  using Keys = std::initializer_list<const char*>;
  auto good = [&](Keys keys) {
    return std::none_of(keys.begin(), keys.end(), [&](const char* k) { return p.IsBad(k); });
  };
  auto report = [&](Keys keys, const std::string& what) { p.AddAtFirstGiven(keys, what); };

  const auto& k = cfg.camera.intrinsics;
  const Keys width_keys = {"camera.intrinsics.cx_px", "camera.intrinsics.width_px"};
  if (good(width_keys) && !(k.cx_px >= 0 && k.cx_px <= k.width_px)) {
    report({"camera.intrinsics.cx_px", "camera.intrinsics.width_px", "camera.intrinsics"},
           "principal point cx = " + Number(k.cx_px) + " px must lie inside the image width [0, " +
               std::to_string(k.width_px) + "]");
  }
  const Keys height_keys = {"camera.intrinsics.cy_px", "camera.intrinsics.height_px"};
  if (good(height_keys) && !(k.cy_px >= 0 && k.cy_px <= k.height_px)) {
    report({"camera.intrinsics.cy_px", "camera.intrinsics.height_px", "camera.intrinsics"},
           "principal point cy = " + Number(k.cy_px) + " px must lie inside the image height [0, " +
               std::to_string(k.height_px) + "]");
  }
  if (good({"camera.backend", "camera.basler.address", "camera.basler.serial"}) &&
      cfg.camera.backend == CameraBackend::kBasler && cfg.camera.basler.address.empty() &&
      cfg.camera.basler.serial.empty()) {
    report({"camera.backend"},
           "basler needs camera.basler.address or camera.basler.serial to find the camera");
  }

  const ScannerModelInfo* model = FindScannerModel(cfg.scanner.model);
  bool rate_ok = good({"scanner.profile_rate_hz"});
  if (good({"scanner.model"}) && !model) {
    std::string names;
    for (const auto& m : KnownScannerModels()) names += (names.empty() ? "" : ", ") + m.name;
    report({"scanner.model"}, "unknown model '" + cfg.scanner.model + "' (known: " + names + ")");
  } else if (rate_ok && model && cfg.scanner.profile_rate_hz > model->max_profile_rate_hz) {
    report({"scanner.profile_rate_hz", "scanner.model"},
           Number(cfg.scanner.profile_rate_hz) + " Hz is above the " + model->name +
               "'s maximum of " + Number(model->max_profile_rate_hz) + " Hz");
    rate_ok = false;  // the exposure check below would only repeat this mistake
  }
  const int points = cfg.scanner.points_per_profile;
  if (good({"scanner.points_per_profile"}) && !IsScannerResolution(points)) {
    report({"scanner.points_per_profile"},
           "must be 160, 320, 640 or 1280, got " + std::to_string(points));
  }
  const double profile_period_s = 1.0 / cfg.scanner.profile_rate_hz;
  if (rate_ok && good({"scanner.exposure_us"}) &&
      std::chrono::duration<double>(cfg.scanner.exposure).count() >= profile_period_s) {
    report({"scanner.exposure_us", "scanner.profile_rate_hz", "scanner"},
           Number(static_cast<double>(cfg.scanner.exposure.count())) +
               " us does not fit in one profile period of " + Number(profile_period_s * 1e6) +
               " us at " + Number(cfg.scanner.profile_rate_hz) + " Hz");
  }

  const Keys tube_keys = {"tube.inner_diameter_mm", "pellet.diameter_mm"};
  if (good(tube_keys) && cfg.tube.inner_diameter_m <= cfg.pellet.diameter_m) {
    report({"tube.inner_diameter_mm", "pellet.diameter_mm", "tube"},
           "the tube's inner diameter of " + Number(cfg.tube.inner_diameter_m * 1e3) +
               " mm leaves no clearance for a pellet of diameter " +
               Number(cfg.pellet.diameter_m * 1e3) + " mm");
  }
  const Keys fit_keys = {"pellet.diameter_mm", "pellet.length_mm", "boat.interior_width_mm",
                         "boat.interior_length_mm"};
  if (good(fit_keys) && std::max(cfg.pellet.diameter_m, cfg.pellet.length_m) >=
                            std::min(cfg.boat.interior_length_m, cfg.boat.interior_width_m)) {
    report({"pellet.diameter_mm", "pellet.length_mm", "boat.interior_width_mm",
            "boat.interior_length_mm", "pellet", "boat"},
           "a pellet does not fit in the boat interior");
  }
  const Keys cup_keys = {"gripper.cup_diameter_mm", "pellet.diameter_mm"};
  if (good(cup_keys) && cfg.gripper.cup_diameter_m > cfg.pellet.diameter_m) {
    report({"gripper.cup_diameter_mm", "pellet.diameter_mm", "gripper"},
           "the cup's " + Number(cfg.gripper.cup_diameter_m * 1e3) +
               " mm is wider than the pellet (" + Number(cfg.pellet.diameter_m * 1e3) +
               " mm): it cannot seal on its end");
  }

  // The safety envelope, then what must lie inside it.
  const SafetyEnvelope& env = cfg.safety;
  bool envelope_ok = p.Has("safety.workspace_min_mm") && p.Has("safety.workspace_max_mm");
  for (int i = 0; envelope_ok && i < 3; ++i) {
    if (env.workspace_min[i] >= env.workspace_max[i]) {
      report({"safety.workspace_min_mm"},
             std::string("xyz").substr(static_cast<std::size_t>(i), 1) + " = " +
                 Number(env.workspace_min[i] * 1e3) + " mm is not below workspace_max_mm (" +
                 Number(env.workspace_max[i] * 1e3) + " mm)");
      envelope_ok = false;
    }
  }
  if (envelope_ok) {
    auto must_be_inside = [&](const char* key, const Eigen::Vector3d& p_Base, const char* what) {
      if (!p.Has(key)) return;
      const std::string violation = env.Violation(p_Base);
      if (!violation.empty()) {
        report({key}, std::string(what) + " lies outside the safety envelope: " + violation);
      }
    };
    must_be_inside("robot.camera_home", cfg.robot.X_BaseTcp_camera_home.translation(),
                   "the camera home TCP position");
    must_be_inside("boat.X_BaseBoat", cfg.boat.X_BaseBoat.translation(), "the boat floor centre");
    must_be_inside("tube.X_BaseTube", cfg.tube.X_BaseTube.translation(), "the tube mouth");
  }

  // The arm must be able to stand where the configuration says.
  const Kr5Kinematics kinematics(cfg.calibration.X_FlangeTcp);
  const int joint = kinematics.Limits().FirstViolation(cfg.robot.home);
  if (good({"robot.home_deg"}) && joint >= 0) {
    report({"robot.home_deg", "robot"},
           "A" + std::to_string(joint + 1) + " = " + Number(RadToDeg(cfg.robot.home[joint])) +
               " deg is outside its limits [" + Number(RadToDeg(kinematics.Limits().min[joint])) +
               ", " + Number(RadToDeg(kinematics.Limits().max[joint])) + "]");
  }
  if (p.Has("robot.camera_home") && p.Has("calibration.X_FlangeTcp") && good({"robot.home_deg"})) {
    const IkResult ik = kinematics.Inverse(cfg.robot.X_BaseTcp_camera_home, cfg.robot.home);
    if (!ik.Reachable()) {
      report({"robot.camera_home"}, "unreachable with X_FlangeTcp: " + ik.reason);
    }
  }
}

// The first line (1-based) that is neither blank, a comment nor a document marker, or 0.
int FirstContentLine(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    if (line.rfind("---", 0) == 0 || line.rfind("...", 0) == 0) continue;
    return number;
  }
  return 0;
}

// The line (1-based) of a document marker that starts a second document, or 0: "---" after
// content or after a first "---", or anything after "...".
int SecondDocumentLine(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  bool content = false;  // the first document has begun
  bool ended = false;    // ... and was closed with "..."
  for (int number = 1; std::getline(in, line); ++number) {
    auto marker = [&](const char* m) {
      return line.rfind(m, 0) == 0 &&
             (line.size() == 3 || line[3] == ' ' || line[3] == '\t' || line[3] == '\r');
    };
    const std::size_t first = line.find_first_not_of(" \t\r");
    const bool blank = first == std::string::npos || line[first] == '#';
    if (marker("---")) {
      if (content || ended) return number;
      content = true;
      continue;
    }
    if (marker("...")) {
      ended = true;
      continue;
    }
    if (blank) continue;
    if (ended) return number;
    content = true;
  }
  return 0;
}

CellConfig Parse(const std::string& text, const std::string& name) {
  Problems problems(name);
  YAML::Node root;
  try {
    // yaml-cpp 0.7's LoadAll never returns on some damaged files (a line starting with a flow
    // indicator, then a broken key): the first document is loaded, a second one found by its
    // marker.
    root = YAML::Load(text);
    const int second = SecondDocumentLine(text);
    if (second > 0) {
      problems.Add(second, "",
                   "a second YAML document (after ---): a cell configuration is one document");
    }
  } catch (const YAML::ParserException& e) {
    problems.Add(e.mark.line + 1, "", "YAML syntax error: " + e.msg);
    throw ConfigError(problems.Sorted());
  }
  if (!root || root.IsNull()) {
    const int content = FirstContentLine(text);
    if (content > 0) {
      problems.Add(content, "",
                   "YAML syntax error: nothing could be read from here on (a line starting with "
                   "',', ']' or '}'?)");
    } else {
      problems.Add(1, "",
                   "the file is empty; a cell configuration needs at least robot, "
                   "calibration and safety");
    }
    throw ConfigError(problems.Sorted());
  }

  CellConfig cfg;
  Section top(problems, root, "", 1);
  if (!top.Present()) throw ConfigError(problems.Sorted());
  Section cell = top.Map("cell");
  cell.String("name", cfg.name);
  cell.Finish();
  ReadRobot(top.Map("robot", true), cfg.robot);
  ReadCamera(top.Map("camera"), cfg.camera);
  ReadScanner(top.Map("scanner"), cfg.scanner);
  ReadCalibration(top.Map("calibration", true), cfg.calibration);
  ReadGeometry(top, cfg);
  Section perception = top.Map("perception");
  perception.Bool("fusion", cfg.perception.fusion);
  perception.Finish();
  top.Finish();
  CrossCheck(cfg, problems);
  if (!problems.Empty()) throw ConfigError(problems.Sorted());
  return cfg;
}

}  // namespace

const std::vector<ScannerModelInfo>& KnownScannerModels() {
  // Scale and offset from REFERENCE.md; the 2900's maximum rate is about 200 Hz (uncertain,
  // model dependent), the 2950/2960 reach 2000 Hz.
  // 2900-50: z about 70-120 mm, the line about 42-58 mm long (REFERENCE.md, the widths
  // uncertain). 2900-100: not in REFERENCE.md; scaled from the 2900-50 about its z0 of 250 mm by
  // the ratio of the calibration scales, 2.5 (uncertain: check against the sensor's datasheet).
  static const std::vector<ScannerModelInfo> models = {
      {"scanCONTROL2900-50", 0.002e-3, 95e-3, 200.0, 0.070, 0.120, 0.042, 0.058},
      {"scanCONTROL2900-100", 0.005e-3, 250e-3, 200.0, 0.1875, 0.3125, 0.105, 0.145},
  };
  return models;
}

const ScannerModelInfo* FindScannerModel(const std::string& name) {
  for (const ScannerModelInfo& m : KnownScannerModels())
    if (m.name == name) return &m;
  return nullptr;
}

bool IsScannerResolution(int points) {
  return points == 160 || points == 320 || points == 640 || points == 1280;
}

bool SafetyEnvelope::Contains(const Eigen::Vector3d& p) const { return Violation(p).empty(); }

std::optional<Joints> PlanTarget(const SafetyEnvelope& envelope, const Kr5Kinematics& kinematics,
                                 const Pose& X_BaseTcp, const Joints& near, std::string* why) {
  const std::string violation = envelope.Violation(X_BaseTcp.translation());
  if (!violation.empty()) {
    *why =
        "target " + FormatKuka(ToKuka(X_BaseTcp)) + " is outside the safety envelope: " + violation;
    return std::nullopt;
  }
  const IkResult ik = kinematics.Inverse(X_BaseTcp, near);
  if (!ik.Reachable() || !ik.nearest) {
    *why = "target " + FormatKuka(ToKuka(X_BaseTcp)) + " is unreachable: " + ik.reason;
    return std::nullopt;
  }
  return ik.solutions[*ik.nearest].q;
}

std::string SafetyEnvelope::Violation(const Eigen::Vector3d& p) const {
  std::string text;
  const char* axes = "XYZ";
  for (int i = 0; i < 3; ++i) {
    char part[160] = "";
    if (std::isnan(p[i])) {
      std::snprintf(part, sizeof part, "%c is not a number", axes[i]);
    } else if (p[i] < workspace_min[i]) {
      std::snprintf(part, sizeof part, "%c = %.1f mm is %.1f mm below the minimum %.1f mm", axes[i],
                    p[i] * 1e3, (workspace_min[i] - p[i]) * 1e3, workspace_min[i] * 1e3);
    } else if (p[i] > workspace_max[i]) {
      std::snprintf(part, sizeof part, "%c = %.1f mm is %.1f mm above the maximum %.1f mm", axes[i],
                    p[i] * 1e3, (p[i] - workspace_max[i]) * 1e3, workspace_max[i] * 1e3);
    }
    if (part[0] != '\0') text += (text.empty() ? "" : "; ") + std::string(part);
  }
  return text;
}

CellConfig ParseCellConfig(const std::string& yaml_text, const std::string& name) {
  return Parse(yaml_text, name);
}

CellConfig LoadCellConfig(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    throw ConfigError("cannot open cell configuration '" + file.string() +
                      "': " + std::strerror(errno));
  }
  if (std::filesystem::is_directory(file)) {
    throw ConfigError("cell configuration '" + file.string() + "' is a directory, not a file");
  }
  std::ostringstream text;
  text << in.rdbuf();
  CellConfig cfg = Parse(text.str(), file.string());
  cfg.source = file;
  return cfg;
}

std::filesystem::path DefaultConfigPath() {
  if (const char* env = std::getenv("BINPICK_CONFIG"); env && *env) return env;
  return BINPICK_DEFAULT_CONFIG;
}

std::string_view ToString(RobotBackend b) { return b == RobotBackend::kTwin ? "twin" : "kuka"; }
std::string_view ToString(CameraBackend b) { return b == CameraBackend::kTwin ? "twin" : "basler"; }
std::string_view ToString(ScannerBackend b) {
  return b == ScannerBackend::kTwin ? "twin" : "scancontrol";
}

}  // namespace binpick::hw

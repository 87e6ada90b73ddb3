// The cell configuration's YAML reader (private to hw/src): problems collected as
// "file:line: key: what", and Section, the getters that read a key of one map, convert it to SI,
// check its range and remember where it was. The schema (which keys, which checks) is
// cell_config.cpp; the scanner catalogue is scanner_catalogue.cpp.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/text.hpp>

namespace binpick::hw::config {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

inline std::string Number(double v) {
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

inline Range Positive(double hi = kInf) { return {0.0, hi, true, false}; }
inline Range NonNegative(double hi = kInf) { return {0.0, hi, false, false}; }
inline Range Between(double lo, double hi) { return {lo, hi, false, false}; }

inline bool IsIpv4(const std::string& text) {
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

inline int LineOf(const YAML::Node& node) { return node.Mark().line + 1; }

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

  /// An address binpick connects to (a controller, a camera, a scanner): one host, so not the
  /// wildcard 0.0.0.0, not a broadcast (255.255.255.255, x.x.x.255) or multicast (224 to 239)
  /// address, not in 0.x.x.x or 240 and above.
  void DeviceAddress(const std::string& key, std::string& out, bool allow_empty) {
    YAML::Node n = Child(key, false);
    if (!n) return;
    if (!n.IsScalar() || !IsIpv4(n.Scalar())) {
      Address(key, out, allow_empty);  // the form's own messages (and an empty value)
      return;
    }
    const std::string value = n.Scalar();
    const int first = std::stoi(value.substr(0, value.find('.')));
    const int last = std::stoi(value.substr(value.rfind('.') + 1));
    std::string why;
    if (value == "0.0.0.0")
      why = "the wildcard address names no device";
    else if (value == "255.255.255.255" || last == 255)
      why = "a broadcast address names no one device";
    else if (first >= 224 && first <= 239)
      why = "a multicast address names no one device";
    else if (first == 0 || first >= 240 || last == 0)
      why = "not an address a device has";
    if (why.empty()) {
      out = value;
    } else {
      Bad(n, key, "'" + value + "': " + why + "; give the device's own address");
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

/// The first line (1-based) that is neither blank, a comment nor a document marker, or 0.
int FirstContentLine(const std::string& text);
/// The line (1-based) of a document marker that starts a second document, or 0.
int SecondDocumentLine(const std::string& text);

}  // namespace binpick::hw::config

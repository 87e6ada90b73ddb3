#include "config_edit.hpp"

#include <cstdio>
#include <fstream>
#include <sstream>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>

namespace binpick::control::internal {

namespace {

struct Line {
  std::string text;
  int indent = 0;   // leading spaces
  std::string key;  // empty: blank, comment, or not a "key:" line
  std::size_t colon = 0;
};

std::vector<std::string> SplitPath(const std::string& path) {
  std::vector<std::string> keys;
  std::string key;
  std::istringstream in(path);
  while (std::getline(in, key, '.')) keys.push_back(key);
  return keys;
}

Line Parse(const std::string& text, int number) {
  Line l;
  l.text = text;
  std::size_t i = 0;
  while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) {
    if (text[i] == '\t')
      throw Error("line " + std::to_string(number) + ": a tab in the indentation");
    ++i;
  }
  l.indent = static_cast<int>(i);
  if (i >= text.size() || text[i] == '#') return l;
  // A plain key up to ": " or a final ":"; sequence items and flow text are not keys.
  if (text[i] == '-' || text[i] == '{' || text[i] == '[') return l;
  const std::size_t colon = text.find(':', i);
  if (colon == std::string::npos) return l;
  if (colon + 1 < text.size() && text[colon + 1] != ' ') return l;
  // "key :" and quoted keys name the same key.
  std::string key = text.substr(i, colon - i);
  while (!key.empty() && key.back() == ' ') key.pop_back();
  if (key.size() >= 2 && (key.front() == '"' || key.front() == '\'') && key.back() == key.front())
    key = key.substr(1, key.size() - 2);
  l.key = key;
  l.colon = colon;
  return l;
}

// Where the comment of a line starts (the " #" outside quotes after `from`), or npos.
std::size_t CommentStart(const std::string& text, std::size_t from) {
  char quote = 0;
  for (std::size_t i = from; i < text.size(); ++i) {
    const char c = text[i];
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '#' && i > 0 && (text[i - 1] == ' ' || text[i - 1] == '\t')) {
      return i - 1;
    }
  }
  return std::string::npos;
}

bool IsContent(const Line& l) {
  const std::size_t first = l.text.find_first_not_of(' ');
  return first != std::string::npos && l.text[first] != '#';
}

// The comment at the end of a key's line ("  # ..."), or "".
std::string TrailingComment(const Line& l) {
  const std::size_t hash = CommentStart(l.text, l.colon);
  if (hash == std::string::npos) return "";
  return l.text.substr(hash);
}

// Index of the line holding `keys`, or -1; `end` gets one past the last line of its block.
int Find(const std::vector<Line>& lines, const std::vector<std::string>& keys, std::size_t* end) {
  std::vector<std::pair<int, std::string>> stack;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const Line& l = lines[i];
    if (l.key.empty()) continue;
    while (!stack.empty() && stack.back().first >= l.indent) stack.pop_back();
    stack.emplace_back(l.indent, l.key);
    if (stack.size() != keys.size()) continue;
    bool same = true;
    for (std::size_t k = 0; k < keys.size() && same; ++k) same = stack[k].second == keys[k];
    if (!same) continue;
    std::size_t e = i + 1;
    std::size_t last = i + 1;
    for (; e < lines.size(); ++e) {
      if (!IsContent(lines[e])) continue;
      // A block sequence may sit at the key's own indentation ("key:" then "- item").
      const bool item = lines[e].indent == l.indent &&
                        lines[e].text.compare(static_cast<std::size_t>(l.indent), 1, "-") == 0;
      if (lines[e].indent <= l.indent && !item) break;
      last = e + 1;
    }
    *end = last;
    return static_cast<int>(i);
  }
  return -1;
}

}  // namespace

std::string SetYamlValue(const std::string& text, const std::string& path,
                         const std::string& value) {
  // A byte-order mark and Windows line ends are kept as they were, and edited without.
  const std::string bom = "\xEF\xBB\xBF";
  if (text.compare(0, bom.size(), bom) == 0)
    return bom + SetYamlValue(text.substr(bom.size()), path, value);
  if (text.find("\r\n") != std::string::npos) {
    std::string plain;
    for (std::size_t i = 0; i < text.size(); ++i)
      if (!(text[i] == '\r' && i + 1 < text.size() && text[i + 1] == '\n')) plain += text[i];
    const std::string edited = SetYamlValue(plain, path, value);
    std::string crlf;
    for (const char c : edited) {
      if (c == '\n') crlf += '\r';
      crlf += c;
    }
    return crlf;
  }
  std::vector<Line> lines;
  {
    std::istringstream in(text);
    std::string t;
    int number = 0;
    while (std::getline(in, t)) lines.push_back(Parse(t, ++number));
  }
  const std::vector<std::string> keys = SplitPath(path);
  if (keys.empty()) throw Error("configuration edit: an empty key path");
  std::size_t end = 0;
  const int at = Find(lines, keys, &end);
  if (at >= 0) {
    const Line& l = lines[static_cast<std::size_t>(at)];
    std::string comment = TrailingComment(l);
    std::string head = l.text.substr(0, l.colon + 1) + " " + value;
    if (!comment.empty()) {
      // Line the comment up where it was, or one space further when the value is longer.
      const std::size_t column = CommentStart(l.text, l.colon);
      if (head.size() < column) head.append(column - head.size(), ' ');
      comment = comment.substr(comment.find('#') - 1);
    }
    Line replaced = Parse(head + comment, at + 1);
    lines.erase(lines.begin() + at, lines.begin() + static_cast<long>(end));
    lines.insert(lines.begin() + at, replaced);
  } else {
    // Missing: add it under its parent (made first when missing too).
    std::string out_text = text;
    std::vector<std::string> parent(keys.begin(), keys.end() - 1);
    int indent = 0;
    std::size_t insert_at = lines.size();
    if (!parent.empty()) {
      std::string parent_path;
      for (const std::string& k : parent) parent_path += (parent_path.empty() ? "" : ".") + k;
      std::size_t parent_end = 0;
      int p = Find(lines, parent, &parent_end);
      if (p < 0) return SetYamlValue(SetYamlValue(text, parent_path, ""), path, value);
      const Line& pl = lines[static_cast<std::size_t>(p)];
      const std::string after = pl.text.substr(pl.colon + 1);
      const std::size_t v = after.find_first_not_of(' ');
      if (v != std::string::npos && after[v] != '#')
        throw Error("configuration edit: line " + std::to_string(p + 1) + ": '" + parent_path +
                    "' holds a value, not the keys under it");
      indent = pl.indent + 2;
      for (std::size_t i = static_cast<std::size_t>(p) + 1; i < parent_end; ++i) {
        if (!lines[i].key.empty()) {
          indent = lines[i].indent;
          break;
        }
      }
      insert_at = parent_end;
    }
    const std::string t = std::string(static_cast<std::size_t>(indent), ' ') + keys.back() + ":" +
                          (value.empty() ? "" : " " + value);
    lines.insert(lines.begin() + static_cast<long>(insert_at),
                 Parse(t, static_cast<int>(insert_at) + 1));
  }
  std::string out;
  for (const Line& l : lines) out += l.text + "\n";
  return out;
}

void WriteNewFile(const std::filesystem::path& file, const std::string& text) {
  std::error_code ec;
  if (std::filesystem::exists(file, ec))
    throw Error("'" + file.string() +
                "' exists already: a configuration is never overwritten; name a new file");
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path(), ec);
  hw::WriteFileWhole(file, text);
}

std::string PoseYaml(double x_mm, double y_mm, double z_mm, double a_deg, double b_deg,
                     double c_deg) {
  char text[200];
  std::snprintf(text, sizeof text, "{xyz_mm: [%.4f, %.4f, %.4f], abc_deg: [%.5f, %.5f, %.5f]}",
                x_mm, y_mm, z_mm, a_deg, b_deg, c_deg);
  return text;
}

std::string RecordYaml(const std::vector<std::pair<std::string, double>>& values) {
  std::string out = "{";
  for (const auto& [key, v] : values) {
    char text[40];
    std::snprintf(text, sizeof text, "%.10g", v);
    out += (out.size() > 1 ? ", " : "") + key + ": " + text;
  }
  return out + "}";
}

}  // namespace binpick::control::internal

// The command line's numbers (hw/numbers.hpp on every numeric option) and its unknown
// subcommands (named, with the nearest known one).
#include <algorithm>
#include <limits>
#include <string>
#include <vector>

#include <binpick/hw/numbers.hpp>
#include <binpick/hw/text.hpp>

#include "commands.hpp"

namespace binpick::control::internal {

namespace {

// The name of the strict checks, so that an option that has its own is not given the default.
const char* const kStrictName = "strict number";

bool HasStrictCheck(CLI::Option* o) {
  try {
    o->get_validator(kStrictName);
    return true;
  } catch (const CLI::OptionNotFound&) {
    return false;
  }
}

CLI::Validator Checked(std::function<std::string(const std::string&)> check,
                       std::string description) {
  return CLI::Validator([check = std::move(check)](std::string& text) { return check(text); },
                        std::move(description), kStrictName);
}

std::string Path(const CLI::App* app) {
  std::string path;
  for (const CLI::App* a = app; a; a = a->get_parent())
    path = a->get_name() + (path.empty() ? "" : " " + path);
  return path;
}

}  // namespace

CLI::Validator RealIn(double min, double max, const std::string& unit) {
  return Checked(
      [=](const std::string& text) {
        const Result<double> v = ParseReal(text, min, max, unit);
        return v ? std::string() : v.Error();
      },
      "NUMBER");
}

void StrictNumbers(CLI::App& app) {
  for (CLI::Option* o : app.get_options()) {
    // The type as CLI11 names it, before the validators' descriptions (":FLOAT in [0 - 1]").
    const std::string full = o->get_type_name();
    const std::string type = full.substr(0, full.find(':'));
    // transform(): checked before the option's own checks, so that their messages never see an
    // empty text or NaN.
    if (HasStrictCheck(o)) continue;
    if (type == "FLOAT") {
      o->transform(RealIn(-1e9, 1e9, ""));
    } else if (type == "INT") {
      o->transform(Checked(
          [](const std::string& text) {
            const Result<std::int64_t> v = ParseInteger(text, std::numeric_limits<int>::min(),
                                                        std::numeric_limits<int>::max());
            return v ? std::string() : v.Error();
          },
          "INTEGER"));
    } else if (type == "UINT") {
      o->transform(Checked(
          [](const std::string& text) {
            const Result<std::uint64_t> v = ParseUnsigned(text);
            return v ? std::string() : v.Error();
          },
          "UNSIGNED"));
    }
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) StrictNumbers(*sub);
}

std::string UnknownSubcommand(const CLI::App& app, const std::vector<std::string>& args) {
  const CLI::App* at = &app;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& word = args[i];
    if (word == "--") return "";
    if (!word.empty() && word[0] == '-') {
      // An option of this level that takes a value takes the next word too.
      const std::string name = word.substr(0, word.find('='));
      const CLI::Option* o = nullptr;
      try {
        o = at->get_option_no_throw(name);
      } catch (...) {
        o = nullptr;
      }
      if (o && o->get_type_size() > 0 && word.find('=') == std::string::npos) ++i;
      continue;
    }
    std::vector<const CLI::App*> subs;
    for (const CLI::App* s : at->get_subcommands([](const CLI::App*) { return true; }))
      subs.push_back(s);
    if (subs.empty()) return "";
    const auto named = std::find_if(subs.begin(), subs.end(),
                                    [&](const CLI::App* s) { return s->check_name(word); });
    if (named != subs.end()) {
      at = *named;
      continue;
    }
    if (at->get_require_subcommand_min() == 0) return "";  // a positional argument
    const CLI::App* nearest = nullptr;
    std::size_t best = std::numeric_limits<std::size_t>::max();
    std::string known;
    for (const CLI::App* s : subs) {
      const std::size_t d = EditDistance(word, s->get_name());
      if (d < best) {
        best = d;
        nearest = s;
      }
      known += (known.empty() ? "" : ", ") + s->get_name();
    }
    std::string message = "unknown subcommand '" + word + "' of '" + Path(at) + "'";
    if (nearest && best <= std::max<std::size_t>(2, word.size() / 3))
      message += " (did you mean '" + nearest->get_name() + "'?)";
    return message + "; the subcommands are " + known;
  }
  return "";
}

}  // namespace binpick::control::internal

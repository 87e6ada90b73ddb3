#include <charconv>
#include <cmath>
#include <cstdio>
#include <system_error>

#include <binpick/hw/numbers.hpp>

namespace binpick {

namespace {

std::string Quoted(std::string_view text) {
  std::string q = "'";
  for (const char c : text.substr(0, 40)) {
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", static_cast<unsigned char>(c));
      q += hex;
    } else {
      q += c;
    }
  }
  if (text.size() > 40) q += "...";
  return q + "'";
}

// The text of a decimal number: an optional sign, digits with at most one point, an optional
// exponent (when `exponent`); nothing else.
bool DecimalForm(std::string_view t, bool exponent) {
  std::size_t i = 0;
  if (i < t.size() && (t[i] == '+' || t[i] == '-')) ++i;
  std::size_t digits = 0;
  bool point = false;
  for (; i < t.size(); ++i) {
    if (t[i] >= '0' && t[i] <= '9') {
      ++digits;
    } else if (t[i] == '.' && !point && exponent) {
      point = true;
    } else {
      break;
    }
  }
  if (digits == 0) return false;
  if (i < t.size() && exponent && (t[i] == 'e' || t[i] == 'E')) {
    ++i;
    if (i < t.size() && (t[i] == '+' || t[i] == '-')) ++i;
    std::size_t exp_digits = 0;
    for (; i < t.size() && t[i] >= '0' && t[i] <= '9'; ++i) ++exp_digits;
    if (exp_digits == 0) return false;
  }
  return i == t.size();
}

std::string_view WithoutPlus(std::string_view t) {
  return !t.empty() && t[0] == '+' ? t.substr(1) : t;
}

}  // namespace

std::string FormatNumber(double value) {
  char b[32];
  std::snprintf(b, sizeof b, "%.15g", value);
  double back = 0;
  if (std::sscanf(b, "%lf", &back) != 1 || back != value)
    std::snprintf(b, sizeof b, "%.17g", value);
  return b;
}

Result<double> ParseReal(std::string_view text, double min, double max, std::string_view unit) {
  using R = Result<double>;
  const std::string u = unit.empty() ? "" : " " + std::string(unit);
  if (text.empty()) return R::Fail("an empty text is not a number");
  if (!DecimalForm(text, true))
    return R::Fail(Quoted(text) + " is not a decimal number" +
                   (u.empty() ? std::string() : " (in" + u + ")"));
  const std::string_view t = WithoutPlus(text);
  double v = 0;
  const auto [end, error] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (error == std::errc::result_out_of_range || !std::isfinite(v))
    return R::Fail(Quoted(text) + " is out of any range a number can have here");
  if (error != std::errc() || end != t.data() + t.size())
    return R::Fail(Quoted(text) + " is not a decimal number");
  if (v < min || v > max)
    return R::Fail(Quoted(text) + u + " is outside " + FormatNumber(min) + " to " +
                   FormatNumber(max) + u);
  return v;
}

Result<std::int64_t> ParseInteger(std::string_view text, std::int64_t min, std::int64_t max) {
  using R = Result<std::int64_t>;
  if (text.empty()) return R::Fail("an empty text is not an integer");
  if (!DecimalForm(text, false)) return R::Fail(Quoted(text) + " is not an integer");
  const std::string_view t = WithoutPlus(text);
  std::int64_t v = 0;
  const auto [end, error] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (error != std::errc() || end != t.data() + t.size() || v < min || v > max)
    return R::Fail(Quoted(text) + " is outside " + std::to_string(min) + " to " +
                   std::to_string(max));
  return v;
}

Result<std::uint64_t> ParseUnsigned(std::string_view text, std::uint64_t max) {
  using R = Result<std::uint64_t>;
  if (text.empty()) return R::Fail("an empty text is not an integer");
  if (!DecimalForm(text, false)) return R::Fail(Quoted(text) + " is not an integer");
  if (text[0] == '-')
    return R::Fail(Quoted(text) + " is negative: a non-negative integer up to " +
                   std::to_string(max) + " is wanted");
  const std::string_view t = WithoutPlus(text);
  std::uint64_t v = 0;
  const auto [end, error] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (error != std::errc() || end != t.data() + t.size() || v > max)
    return R::Fail(Quoted(text) + " is outside 0 to " + std::to_string(max));
  return v;
}

}  // namespace binpick

#include "krl_lexer.hpp"

#include <cmath>

#include <binpick/hw/numbers.hpp>

namespace binpick::krl::internal {

std::vector<Token> Lex(const std::string& text, const std::string& file,
                       std::vector<std::string>& errors) {
  std::vector<Token> out;
  int line = 1;
  std::size_t i = 0;
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) i = 3;  // a UTF-8 byte-order mark
  bool line_start = true;
  // A file that is not text (a NUL byte, or mostly bytes no editor writes) is one problem, not
  // a line of raw bytes for each.
  std::size_t odd = 0;
  for (const char ch : text) {
    const auto u = static_cast<unsigned char>(ch);
    if (u == 0) {
      odd = text.size();
      break;
    }
    odd += u < 0x20 && ch != '\n' && ch != '\r' && ch != '\t' && ch != '\f';
  }
  if (odd * 20 > text.size()) {
    errors.push_back(file + ": not a KRL source text (binary content)");
    out.push_back({Token::Kind::kEnd, "", 0, false, 1});
    return out;
  }
  // Past this many problems the rest are counted, not listed.
  constexpr std::size_t kMostErrors = 50;
  std::size_t unlisted = 0;
  const auto error = [&](const std::string& what) {
    if (errors.size() >= kMostErrors) {
      ++unlisted;
      return;
    }
    errors.push_back(file + ":" + std::to_string(line) + ": " + what);
  };
  while (i < text.size()) {
    const char c = text[i];
    if (c == '\n') {
      out.push_back({Token::Kind::kEndOfLine, "", 0, false, line});
      ++line;
      ++i;
      line_start = true;
      continue;
    }
    if (c == ' ' || c == '\t' || c == '\r') {
      ++i;
      continue;
    }
    if (c == ';' || (c == '&' && line_start)) {  // a comment, a fold, a header line
      while (i < text.size() && text[i] != '\n') ++i;
      continue;
    }
    line_start = false;
    if (NameStart(c)) {
      std::size_t j = i + 1;
      while (j < text.size() && NameChar(text[j])) ++j;
      out.push_back({Token::Kind::kName, Upper(text.substr(i, j - i)), 0, false, line});
      i = j;
      continue;
    }
    if (c == '#') {
      std::size_t j = i + 1;
      while (j < text.size() && NameChar(text[j])) ++j;
      if (j == i + 1) {
        error("'#' without an enumeration value after it");
      } else {
        out.push_back({Token::Kind::kEnum, Upper(text.substr(i, j - i)), 0, false, line});
      }
      i = j;
      continue;
    }
    if (std::isdigit(static_cast<unsigned char>(c)) ||
        (c == '.' && i + 1 < text.size() &&
         std::isdigit(static_cast<unsigned char>(text[i + 1])))) {
      std::size_t j = i;
      bool integer = true;
      while (j < text.size() && std::isdigit(static_cast<unsigned char>(text[j]))) ++j;
      if (j < text.size() && text[j] == '.') {
        integer = false;
        ++j;
        while (j < text.size() && std::isdigit(static_cast<unsigned char>(text[j]))) ++j;
      }
      if (j < text.size() && (text[j] == 'E' || text[j] == 'e')) {
        std::size_t k = j + 1;
        if (k < text.size() && (text[k] == '+' || text[k] == '-')) ++k;
        if (k < text.size() && std::isdigit(static_cast<unsigned char>(text[k]))) {
          integer = false;
          j = k;
          while (j < text.size() && std::isdigit(static_cast<unsigned char>(text[j]))) ++j;
        }
      }
      Token t{Token::Kind::kNumber, text.substr(i, j - i), 0, integer, line};
      // No exception escapes for a literal past a double's range (the fuzzer's second find:
      // std::stod threw on 1e999); KRL's INT is 32 bits.
      const Result<double> value = ParseReal(t.text);
      if (!value) {
        error("the number " + t.text.substr(0, 40) + " is out of range");
      } else if (integer && std::abs(*value) > 2147483647.0) {
        error("the integer " + t.text.substr(0, 40) +
              " is outside KRL's INT range (-2147483648 to 2147483647)");
      } else {
        t.number = *value;
      }
      out.push_back(t);
      i = j;
      continue;
    }
    if (c == '\'') {  // 'B0101' (bits) or 'H1F' (hex): an INT
      const std::size_t end = text.find('\'', i + 1);
      const std::size_t eol = text.find('\n', i + 1);
      const std::string body = end == std::string::npos || (eol != std::string::npos && eol < end)
                                   ? std::string()
                                   : text.substr(i + 1, end - i - 1);
      const char base = body.empty() ? '\0' : static_cast<char>(std::toupper(body[0]));
      const std::string digits = body.size() > 1 ? body.substr(1) : std::string();
      const bool bits = base == 'B' && !digits.empty() && digits.size() <= 32 &&
                        digits.find_first_not_of("01") == std::string::npos;
      const bool hex = base == 'H' && !digits.empty() && digits.size() <= 8 &&
                       digits.find_first_not_of("0123456789abcdefABCDEF") == std::string::npos;
      if (!bits && !hex) {
        error("a literal in quotes '...' is 'B' and up to 32 bits or 'H' and up to 8 hex digits");
        i = end == std::string::npos ? text.size() : end + 1;
        continue;
      }
      Token t{Token::Kind::kNumber, text.substr(i, end - i + 1), 0, true, line};
      t.number = static_cast<double>(std::stoull(digits, nullptr, bits ? 2 : 16));
      out.push_back(t);
      i = end + 1;
      continue;
    }
    if (c == '"') {
      const std::size_t end = text.find('"', i + 1);
      const std::size_t eol = text.find('\n', i + 1);
      if (end == std::string::npos || (eol != std::string::npos && eol < end)) {
        error("a string without its closing '\"'");
        i = eol == std::string::npos ? text.size() : eol;
        continue;
      }
      out.push_back({Token::Kind::kString, text.substr(i + 1, end - i - 1), 0, false, line});
      i = end + 1;
      continue;
    }
    static const char* two[] = {"==", "<>", "<=", ">="};
    bool matched = false;
    for (const char* s : two) {
      if (text.compare(i, 2, s) == 0) {
        out.push_back({Token::Kind::kSymbol, s, 0, false, line});
        i += 2;
        matched = true;
        break;
      }
    }
    if (matched) continue;
    if (std::string("=<>+-*/:,.()[]{}").find(c) != std::string::npos) {
      out.push_back({Token::Kind::kSymbol, std::string(1, c), 0, false, line});
      ++i;
      continue;
    }
    error(std::string("unexpected character '") + c + "'");
    ++i;
  }
  if (unlisted > 0)
    errors.push_back(file + ": " + std::to_string(unlisted) + " more problems of the lexer");
  out.push_back({Token::Kind::kEndOfLine, "", 0, false, line});
  out.push_back({Token::Kind::kEnd, "", 0, false, line});
  return out;
}

}  // namespace binpick::krl::internal

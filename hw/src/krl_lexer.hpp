// The KRL lexer: a module's text as tokens, one kEndOfLine per line (KRL is line-oriented).
// Internal to the KRL front end (krl_parser.cpp).
#pragma once

#include <cctype>
#include <string>
#include <vector>

namespace binpick::krl::internal {

struct Token {
  enum class Kind { kName, kNumber, kString, kEnum, kSymbol, kEndOfLine, kEnd };
  Kind kind = Kind::kEnd;
  std::string text;  // names and enums upper-cased (KRL is case-blind); symbols as written
  double number = 0;
  bool integer = false;
  int line = 0;
};

inline std::string Upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

inline bool NameStart(char c) {
  return std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == '$';
}
inline bool NameChar(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }

/// The tokens of `text`; what cannot be a token is reported in `errors` as "file:line: what"
/// and skipped.
std::vector<Token> Lex(const std::string& text, const std::string& file,
                       std::vector<std::string>& errors);

}  // namespace binpick::krl::internal

// The calibrations' messages: a printf format of up to three numbers. Internal to perception.
#pragma once

#include <cstdio>
#include <string>

namespace binpick::perception::internal {

inline std::string Format(const char* format, double a, double b = 0.0, double c = 0.0) {
  char text[240];
  std::snprintf(text, sizeof text, format, a, b, c);
  return text;
}

}  // namespace binpick::perception::internal

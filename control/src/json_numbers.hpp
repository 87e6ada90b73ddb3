// Numbers read from JSON records (scan.json, views.json, sweeps.json) as strictly as
// hw/numbers.hpp reads text: an integer must be a JSON integer within the stated range (a float
// such as 9e136 is refused, never converted), a real must be a finite JSON number. Private to
// control/.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/numbers.hpp>

namespace binpick::control::internal {

/// `key` of `object` as an integer in [min, max]; throws binpick::Error naming `where` and key.
inline std::int64_t JsonInteger(const nlohmann::json& object, const char* key, std::int64_t min,
                                std::int64_t max, const std::string& where) {
  if (!object.is_object() || !object.contains(key)) throw Error(where + ": " + key + " is missing");
  const nlohmann::json& v = object[key];
  std::int64_t value = 0;
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(max))
      throw Error(where + ": " + key + ": " + v.dump() + " is outside " + std::to_string(min) +
                  " to " + std::to_string(max));
    value = static_cast<std::int64_t>(u);
  } else if (v.is_number_integer()) {
    value = v.get<std::int64_t>();
  } else {
    throw Error(where + ": " + key + ": expected an integer, got " + v.dump().substr(0, 40));
  }
  if (value < min || value > max)
    throw Error(where + ": " + key + ": " + std::to_string(value) + " is outside " +
                std::to_string(min) + " to " + std::to_string(max));
  return value;
}

/// `key` of `object` as a finite real in [min, max].
inline double JsonReal(const nlohmann::json& object, const char* key, double min, double max,
                       const std::string& where) {
  if (!object.is_object() || !object.contains(key)) throw Error(where + ": " + key + " is missing");
  const nlohmann::json& v = object[key];
  if (!v.is_number())
    throw Error(where + ": " + key + ": expected a number, got " + v.dump().substr(0, 40));
  const double value = v.get<double>();
  if (!(value >= min && value <= max))
    throw Error(where + ": " + key + ": " + FormatNumber(value) + " is outside " +
                FormatNumber(min) + " to " + FormatNumber(max));
  return value;
}

}  // namespace binpick::control::internal

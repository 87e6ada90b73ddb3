// The one parser of numbers written by people and files (the command line, poses.csv, the scan
// and calibration records): the whole text must be one decimal number. Refused, with a sentence
// that quotes the text: an empty text, NaN and infinity in any spelling, hexadecimal, trailing
// characters, and a value outside the stated range (no saturation: -1 is not a large unsigned,
// 1e23 is not the largest one). Integers are written as integers ("1e3" is not one).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>

#include <binpick/hw/result.hpp>

namespace binpick {

/// A finite decimal number within [min, max]; `unit` ("mm", "deg", "") goes into the message.
Result<double> ParseReal(std::string_view text, double min = -std::numeric_limits<double>::max(),
                         double max = std::numeric_limits<double>::max(),
                         std::string_view unit = "");

/// An integer within [min, max].
Result<std::int64_t> ParseInteger(std::string_view text,
                                  std::int64_t min = std::numeric_limits<std::int64_t>::min(),
                                  std::int64_t max = std::numeric_limits<std::int64_t>::max());

/// A non-negative integer up to `max` (a minus sign is refused, never wrapped round).
Result<std::uint64_t> ParseUnsigned(std::string_view text,
                                    std::uint64_t max = std::numeric_limits<std::uint64_t>::max());

/// How a number prints in those messages: the shortest text that reads back the same.
std::string FormatNumber(double value);

}  // namespace binpick

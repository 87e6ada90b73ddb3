// Edits of a cell configuration's text that keep the rest of it as written: comments, order and
// the user's own values. binpick calibrate writes its results this way into a new file.
// Private to control/.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace binpick::control::internal {

/// Sets the key at `path` (dotted: "calibration.X_FlangeCamera") to `value` (YAML flow text:
/// "12.5", "[1, 2]", "{xyz_mm: [0, 0, 1], abc_deg: [0, 0, 0]}") in the block-style YAML `text`.
/// A key that is there keeps its line's comment and indentation; its old value, on its line or in
/// the block under it, is replaced. A missing key is added at the end of its parent mapping
/// (parents made as needed). Windows line ends and a byte-order mark are kept. Throws
/// binpick::Error naming the line when the text is not block
/// YAML the edit understands (a tab in the indentation, a parent that holds a value).
std::string SetYamlValue(const std::string& text, const std::string& path,
                         const std::string& value);

/// Writes `text` to a new file; throws binpick::Error when the file exists already (a config is
/// never silently overwritten) or cannot be written.
void WriteNewFile(const std::filesystem::path& file, const std::string& text);

/// "{xyz_mm: [x, y, z], abc_deg: [a, b, c]}" with enough digits for a calibration (1 um, 1e-5 deg).
std::string PoseYaml(double x_mm, double y_mm, double z_mm, double a_deg, double b_deg,
                     double c_deg);

/// "{key: value, ...}" of numbers, 10 significant digits (whole numbers as they are).
std::string RecordYaml(const std::vector<std::pair<std::string, double>>& values);

}  // namespace binpick::control::internal

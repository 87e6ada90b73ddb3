// What the twin's commands (scene, scan) write alike: the output folder, the ground truth, the
// settling progress. Private to control/; only in builds with the twin.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/hw/cell_config.hpp>
#include <binpick/twin/cell_world.hpp>

namespace binpick::control::internal {

/// Creates the folder and checks now, not after a long simulation, that it can be written.
std::filesystem::path PrepareOutputFolder(const std::string& folder);

/// Writes text; throws binpick::Error naming the file when it cannot (disk full included).
void WriteText(const std::filesystem::path& file, const std::string& text);

/// The pile's ground truth: base frame, mm and unit axes.
nlohmann::json TruthJson(const twin::CellWorld& world, const std::vector<twin::PelletTruth>& truths,
                         const hw::CellConfig& cfg, std::uint64_t seed, int pellets, int layers);

/// A progress line every 0.1 s simulated while a pile settles.
std::function<void(double, double)> SettlingProgress(std::ostream& err);

}  // namespace binpick::control::internal

// The default cell configuration (scenes/cell.yaml) for tests and benchmarks, loaded once.
#pragma once

#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

#include <binpick/hw/cell_config.hpp>

namespace binpick::test {

inline const hw::CellConfig& Config() {
  static const hw::CellConfig config =
      hw::LoadCellConfig(std::string(BINPICK_SCENES_DIR) + "/cell.yaml");
  return config;
}

/// scenes/cell.yaml with perception.fusion switched on, written as `file`.
inline std::filesystem::path WriteConfigWithFusion(const std::filesystem::path& file) {
  std::ifstream in(std::string(BINPICK_SCENES_DIR) + "/cell.yaml");
  std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const std::string off = "  fusion: false";
  const std::size_t at = text.find(off);
  if (at == std::string::npos) throw std::runtime_error("scenes/cell.yaml has no '" + off + "'");
  text.replace(at, off.size(), "  fusion: true");
  std::filesystem::create_directories(file.parent_path());
  std::ofstream(file) << text;
  return file;
}

}  // namespace binpick::test

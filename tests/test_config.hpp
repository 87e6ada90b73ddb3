// The default cell configuration (scenes/cell.yaml) for tests and benchmarks, loaded once.
#pragma once

#include <string>

#include <binpick/hw/cell_config.hpp>

namespace binpick::test {

inline const hw::CellConfig& Config() {
  static const hw::CellConfig config =
      hw::LoadCellConfig(std::string(BINPICK_SCENES_DIR) + "/cell.yaml");
  return config;
}

}  // namespace binpick::test

// libFuzzer target: the cell configuration loader on any YAML text. Every problem is a
// ConfigError (file:line: key: what), never a crash or an uncaught exception of another kind.
#include <cstddef>
#include <cstdint>
#include <string>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)binpick::hw::ParseCellConfig(text, "fuzz.yaml");
  } catch (const binpick::Error&) {
  }
  return 0;
}

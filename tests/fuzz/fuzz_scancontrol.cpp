// libFuzzer target: the scanCONTROL raw-profile decoder on any bytes, at each point count the
// sensors have and for each known model, and the 1394 cycle-time words. A buffer that is not a
// profile is a DeviceError, never a read outside it.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/profile_scanner.hpp>

#include "scancontrol_decode.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  static const int kPoints[] = {160, 320, 640, 1280, 0, 1, 1279};
  const int points = kPoints[data[0] % 7];
  const auto& models = binpick::hw::KnownScannerModels();
  if (models.empty()) return 0;
  const auto& model = models[data[1] % models.size()];
  const std::span<const std::uint8_t> raw(data + 2, size - 2);
  try {
    (void)binpick::hw::DecodeScanControlProfile(raw, points, model, data[1] % 4);
  } catch (const binpick::Error&) {
  }
  for (std::size_t at = 0; at + 4 <= raw.size(); at += 4) {
    std::uint32_t word = 0;
    std::memcpy(&word, raw.data() + at, 4);
    (void)binpick::hw::DecodeCycleTime(word);
  }
  return 0;
}

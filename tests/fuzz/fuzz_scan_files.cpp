// libFuzzer target: the saved scan's readers (profiles.bin, poses.csv, scan.json) and the
// calibration records (views.json, sweeps.json); the input's first byte picks the reader. Bad
// input is a binpick::Error that says where, never a crash, an allocation the file does not pay
// for, or another exception.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include <binpick/hw/errors.hpp>
#include <binpick/perception/cloud.hpp>

#include "calibration_session.hpp"
#include "scan_folder.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    switch (data[0] % 5) {
      case 0:
        (void)binpick::perception::ParseProfiles(bytes, "profiles.bin");
        break;
      case 1:
        (void)binpick::perception::ParsePosesCsv(bytes, "poses.csv");
        break;
      case 2:
        (void)binpick::control::internal::ParseScanJson(bytes, "scan.json");
        break;
      case 3:
        (void)binpick::control::internal::ParseViewsJson(bytes, "views.json");
        break;
      default:
        (void)binpick::control::internal::ParseSweepsJson(bytes, "sweeps.json");
        break;
    }
  } catch (const binpick::Error&) {
  }
  return 0;
}

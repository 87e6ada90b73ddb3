// The laser line scanner behind the hardware interface: a Micro-Epsilon scanCONTROL on the cell,
// synthetic profiles in the twin.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <binpick/hw/device.hpp>
#include <binpick/hw/time.hpp>

namespace binpick::hw {

/// One point of a profile in the scanner frame: x across the laser line, z along the measuring
/// direction (distance from the sensor), both in m. A point without a reflection has NaN
/// coordinates and zero intensity.
struct ProfilePoint {
  float x_m = std::nanf("");
  float z_m = std::nanf("");
  std::uint16_t intensity = 0;  // reflection strength, device units (0 = none)
  bool Valid() const { return !std::isnan(z_m); }
};

/// One laser profile, exactly as the device gives it: points in sensor coordinates, a counter
/// and a timestamp; no robot pose (poses are matched by time, see PoseHistory).
struct Profile {
  Timestamp stamp{};                 // cell clock, middle of the exposure
  std::uint32_t counter = 0;         // the device's profile counter; gaps mean lost profiles
  std::vector<ProfilePoint> points;  // always the configured point count, in sensor order
};

struct ScannerInfo {
  std::string model;  // e.g. "scanCONTROL2900-50"
  std::string serial;
  int points_per_profile = 0;
  double profile_rate_hz = 0.0;  // Hz
  double range_min_m = 0.0;      // measuring range along z, m
  double range_max_m = 0.0;
  double line_width_near_m = 0.0;  // length of the laser line at range_min_m, m
  double line_width_far_m = 0.0;   // ... and at range_max_m
};

struct AcquisitionStats {
  std::uint64_t profiles = 0;       // delivered
  std::uint64_t lost_profiles = 0;  // counter gaps and overflows of the buffer
};

/// Threading: StartAcquisition/StopAcquisition and Read from one consumer thread; the device's
/// own acquisition thread fills a bounded buffer between them.
class ProfileScanner : public Device {
 public:
  using Device::Device;

  /// Starts streaming at the configured profile rate. Requires kActive.
  virtual void StartAcquisition() = 0;

  /// Takes up to max_profiles buffered profiles, in counter order, waiting up to `timeout`
  /// (cell clock) for the first. Returns an empty vector on timeout. Throws DeviceError when the
  /// device is lost.
  virtual std::vector<Profile> Read(std::size_t max_profiles,
                                    std::chrono::milliseconds timeout) = 0;

  /// Stops streaming; profiles still buffered stay readable.
  virtual void StopAcquisition() = 0;

  /// Requires kInactive or kActive.
  virtual ScannerInfo Info() const = 0;
  virtual AcquisitionStats Stats() const = 0;
};

}  // namespace binpick::hw

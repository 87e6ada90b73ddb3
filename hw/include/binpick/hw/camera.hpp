// The 2D camera behind the hardware interface: a Basler GigE Vision camera through Aravis on
// the cell, an offscreen MuJoCo rendering in the twin.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include <binpick/hw/device.hpp>
#include <binpick/hw/time.hpp>

namespace binpick::hw {

/// A mono 8-bit image, rows top to bottom, no padding.
struct Image {
  Timestamp stamp{};  // cell clock, middle of the exposure
  std::uint64_t frame_id = 0;
  int width = 0;                     // px
  int height = 0;                    // px
  std::vector<std::uint8_t> pixels;  // width * height

  std::uint8_t At(int x, int y) const {
    return pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                  static_cast<std::size_t>(x)];
  }
};

struct CameraInfo {
  std::string model;
  std::string serial;
  int width = 0;   // px
  int height = 0;  // px
};

/// Threading: all calls from one thread.
class Camera : public Device {
 public:
  using Device::Device;

  /// Triggers one exposure (software trigger) or, with the line trigger configured, waits for the
  /// next externally triggered one, and returns the frame. Requires kActive. Throws TimeoutError
  /// when no complete frame arrives within the timeout (cell clock), DeviceError when the camera
  /// fails.
  virtual Image Grab(std::chrono::milliseconds timeout) = 0;

  /// Exposure time and analogue gain; take effect from the next Grab(). Requires kInactive or
  /// kActive. Throws DeviceError when the camera refuses the value (with the allowed range).
  virtual void SetExposure(std::chrono::microseconds exposure) = 0;
  virtual void SetGain(double gain_db) = 0;

  /// Requires kInactive or kActive.
  virtual CameraInfo Info() const = 0;
};

}  // namespace binpick::hw

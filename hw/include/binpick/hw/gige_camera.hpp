// The GigE Vision camera (the cell's Basler) through Aravis 0.8: discovery, and a hw::Camera.
// Aravis and GLib stay in gige_camera.cpp.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <binpick/hw/camera.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/time.hpp>

namespace binpick::hw {

/// A device that answered GigE Vision (or USB3 Vision) discovery.
struct GigEDeviceInfo {
  std::string id;  // Aravis's device id, e.g. "Basler-21234567"
  std::string vendor;
  std::string model;
  std::string serial;
  std::string address;   // IPv4 address for GigE Vision devices
  std::string protocol;  // "GigEVision", "USB3Vision"
};

/// Broadcasts a discovery and lists every device that answered (takes about a second).
std::vector<GigEDeviceInfo> DiscoverGigEDevices();

struct GigECameraStats {
  std::uint64_t frames = 0;             // complete frames returned by Grab
  std::uint64_t incomplete_frames = 0;  // frames with missing packets (reported, then retried)
  std::uint64_t timeouts = 0;           // grabs that got no frame in time
  std::uint64_t reopens = 0;            // recoveries after the camera dropped control
  std::uint64_t stream_completed = 0;   // the Aravis stream's own counters, over all streams
  std::uint64_t stream_failures = 0;
  std::uint64_t stream_underruns = 0;
  std::uint64_t missing_packets = 0;
  std::uint64_t resent_packets = 0;
};

/// hw::Camera over Aravis.
///
/// - Configure opens the camera by camera.basler.address, or finds it by serial in a discovery;
///   checks the serial when both are set; sets Mono8, exposure, gain, the trigger (software, or
///   camera.basler.line_trigger_source), GevSCPSPacketSize and GevSCPD; creates the stream with a
///   pool of camera.basler.buffers buffers.
/// - Activate starts acquisition; each Grab() triggers (software) or waits for the line, and
///   every buffer goes back to the pool whatever happens.
/// - A frame with missing packets is logged and retried (camera.basler.frame_retries times),
///   then Grab throws DeviceError with the stream statistics.
/// - No frame in time: Grab checks that the camera still answers. If it does, TimeoutError; if
///   it does not, or Aravis reported control lost (heartbeat), the camera is released and
///   reopened at the next Grab, with every setting applied again.
/// Opening (in Configure, and a reopen) takes at most the longer of camera.basler.timeout_ms and
/// 1 s: a camera that answers discovery but not its register reads fails with TimeoutError then
/// (the open goes on, abandoned, on a thread of its own and lets go of what it opened; the next
/// open waits for it first, within the same bound, and never runs beside it).
/// A Grab takes at most its timeout while the camera answers; one that finds the camera gone
/// also waits out Aravis's GVCP timeouts (about 2.5 s for the check, and a few seconds more for
/// releasing the lost camera and trying to reopen it at the next Grab).
/// Threading: all calls from one thread (Aravis's heartbeat thread only raises a flag).
class GigECamera final : public Camera {
 public:
  GigECamera(std::string name, CameraConfig config, std::shared_ptr<const Clock> clock);
  ~GigECamera() override;

  Image Grab(std::chrono::milliseconds timeout) override;
  void SetExposure(std::chrono::microseconds exposure) override;
  void SetGain(double gain_db) override;
  CameraInfo Info() const override;

  GigECameraStats Stats() const;
  /// One line of the stream statistics, for the log.
  std::string StatsLine() const;

 protected:
  void OnConfigure() override;
  void OnActivate() override;
  void OnDeactivate() override;
  void OnCleanup() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::hw

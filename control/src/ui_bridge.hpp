// What the operator page shows, made from the cell: the cell controller's observer records (the
// scans, detections, grasps, images, states and log) and the robot's pose stream, turned into the
// hub's topics (ui_hub.hpp) by a worker thread of its own. The controller's thread only copies
// what it is handed into a slot (the decimation, the PNG encoding, the JSON are the worker's), so
// the page costs the cell a copy per record and never a wait. Private to control/.
//
// Topics (JSON unless said; lengths in mm, angles in degrees, times in s, as the keys say):
//   cell        the boat, the tube, the pellet, the mode ("twin", "kuka-twin", "cell", "idle")
//   robot       joints_deg, the TCP pose, the arm's frame origins (frames_mm), vacuum
//   cloud       binary: "BPC1", uint32 count, then count x (x, y, z) float32, mm, in the base frame
//   scan        the last scan's counts: points, points_shown, cell_mm
//   detections  the last scan's pellets: rank, posture, centre_mm, axis, grasp_mm, confidence
//   grasp       the pellet being picked: its rank, the grasp pose, the approach, the tilt
//   camera      the boat from the camera home pose: PNG (base64), its size
//   tube        the tube's view: PNG (base64), the mouth found (centre_px, radius_px), clear
//   state       the state machine's state, paused, the counters, the cycle times
//   log         the log's last lines
//   report      at the end: report.json and its pictures' names
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/cell_controller.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/robot.hpp>
#include <binpick/perception/cloud.hpp>

#include "ui_hub.hpp"

namespace binpick::control::internal {

/// The cloud thinned for a browser: the highest point of each square cell of the XY plane, the
/// cell grown until at most `max_points` remain. Returns the points (m) and sets *cell_m.
std::vector<Eigen::Vector3f> DecimateCloud(const std::vector<Eigen::Vector3f>& points_m,
                                           std::size_t max_points, double* cell_m);
/// The binary "cloud" frame of those points (mm, float32, little-endian as the host).
std::string CloudFrame(const std::vector<Eigen::Vector3f>& points_m);
std::string Base64(std::string_view bytes);

class UiBridge {
 public:
  struct Options {
    std::string mode = "twin";  // twin | kuka-twin | cell | idle
    std::size_t max_cloud_points = 40000;
    int image_scale_down = 2;  // the page's images at half the camera's size
  };
  UiBridge(UiHub& hub, const hw::CellConfig& cfg, Options options);
  ~UiBridge();
  UiBridge(const UiBridge&) = delete;
  UiBridge& operator=(const UiBridge&) = delete;

  /// The robot whose pose stream the page's arm follows (LatestState(), thread-safe), or none:
  /// published on every move and once a second while it stands. Once FollowRobot(nullptr)
  /// returns the old one is no longer used.
  void FollowRobot(hw::Robot* robot);
  /// The controller, for its pause state (read by the worker: thread-safe calls only). Once
  /// Controller(nullptr) returns the old one is no longer used.
  void Controller(const CellController* controller);
  /// `inner` with the page's records added; each of inner's callbacks is called first.
  /// `pellets_left`, when given, counts what is left (the twin knows; the cell estimates from the
  /// last scan); it is called on the controller's thread when a pellet was placed or a scan taken.
  ClearObserver Wrap(ClearObserver inner, std::function<int()> pellets_left = {});
  /// A line for the page's log (the idle page's dry run, the command's own messages).
  void Line(const std::string& line);
  /// The run ended: the report, and which pictures it has (names).
  void Finished(const ClearReport& r, const nlohmann::json& report);
  /// The idle page's devices and dry run.
  void Idle(const nlohmann::json& idle);
  /// Waits (up to `timeout`) until the worker has published everything handed to it so far.
  void Flush(std::chrono::milliseconds timeout);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::control::internal

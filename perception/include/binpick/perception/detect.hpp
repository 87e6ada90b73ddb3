// Pellet poses from a scan: the cloud in the base frame to ranked pellet hypotheses.
//
// The scan looks down into the boat, so what it sees is a height field: the cloud is binned
// into a height map over the boat's interior (the boat frame's x-y grid, the highest point per
// cell), and everything after works on that grid, where neighbours are array offsets rather
// than k-d tree searches:
//  1. conditioning: points outside the interior, on its floor or at its walls are dropped;
//  2. normals from a small plane fit around each cell (cells across a height step left out);
//  3. segmentation: region growing from the highest cells, across neighbours whose heights and
//     normals agree; cells at a step (an edge of a pellet) are not grown through, so pellets that
//     touch stay apart;
//  4. each region is a flat end (its normals all alike) or a cylindrical side (normals turning
//     about one direction, the axis). An end gives the axis (its normal) and, from a circle of
//     the pellet's radius fitted to its rim, the centre half a length below. A side gives the
//     axis line from the surface points moved one radius inwards along their normals, refined by
//     a circle fit across the axis, and the centre from the visible extent along it;
//  5. an end and a side of the same pellet (a slanted one) become one detection;
//  6. ranking: the highest, best fitted and most completely seen first.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/pellet_posture.hpp>
#include <binpick/perception/cloud.hpp>

namespace binpick::perception {

enum class SurfaceKind { kEnd, kSide, kEndAndSide };
using hw::PelletPosture;  // axis within 15 deg of vertical: standing; of horizontal: lying
using hw::ToString;

struct Detection {
  Eigen::Vector3d centre_Base = Eigen::Vector3d::Zero();  // m
  Eigen::Vector3d axis_Base = Eigen::Vector3d::UnitZ();   // unit, pointing up (either end)
  PelletPosture posture = PelletPosture::kStanding;
  SurfaceKind seen = SurfaceKind::kEnd;
  Eigen::Vector3d grasp_Base = Eigen::Vector3d::Zero();      // where the cup's tip goes, m
  Eigen::Vector3d approach_Base = Eigen::Vector3d::UnitZ();  // the gripped surface's normal (out)
  double top_m = 0.0;       // height of the highest point above the boat floor
  double fit_rms_m = 0.0;   // residual of the fit
  double coverage = 0.0;    // seen area / the area this surface would show unoccluded, 0..1
  double confidence = 0.0;  // 0..1
  int cells = 0;            // height-map cells behind it
  int rank = 0;             // 1 = pick first
};

struct DetectOptions {
  double cell_m = 0.0004;             // height-map cell
  double floor_clearance_m = 0.0012;  // cells this close to the floor are floor
  double wall_margin_m = 0.001;       // ... and this close to a wall, wall
  double step_m = 0.0008;           // a height step between neighbours larger than this is an edge
  double normal_angle_deg = 14.0;   // neighbours whose normals differ more are not grown across
  double plane_angle_deg = 5.0;     // an end's cells: normals within this of the end's mean
  double min_end_width_m = 0.0015;  // an end narrower than this (1 sigma of its cells) is not one
  double min_area_m2 = 12e-6;       // smaller regions are left out (slivers, glints)
};

struct DetectResult {
  std::vector<Detection> detections;  // ranked
  std::string empty_reason;           // why there is nothing, when there is nothing
  int regions = 0;                    // segmented before fitting
  double latency_s = 0.0;             // wall time of Detect()
};

/// Finds the pellets of a scan. Never throws on bad data: an empty or unusable cloud gives no
/// detections and a reason.
DetectResult Detect(const Cloud& cloud, const hw::BoatConfig& boat, const hw::PelletConfig& pellet,
                    const DetectOptions& options = {});

}  // namespace binpick::perception

// 2D/3D fusion (the reference system's fuse_data): each pellet found in the scan is looked for in
// the camera's image, and what the image says refines where the scan put it.
//
// For every detection:
//  1. its region: the pellet as the scan estimated it (a cylinder of the known size) projected
//     into the image, with a margin;
//  2. edges in the region: Sobel gradients, then Canny's hysteresis on them;
//  3. a standing pellet (axis near vertical): its upper end is a circle; a Hough transform on the
//     edge pixels' gradients (each votes one radius along its gradient, the radius the projected
//     end should have) finds the circle's centre, refined by a least-squares circle fit to the
//     edge pixels near it; its ray, met with the end's plane, is where the image puts the end's
//     centre;
//  4. a lying or slanted pellet: the base edge of each end (where the end meets the side) is a
//     line across the projected axis; a Hough transform for lines at that angle finds it, and its
//     crossing with the projected axis, brought back to the 3D axis (the nearest point of the axis
//     to the crossing's ray), is where the image puts that end along the axis;
//  5. the 3D and 2D estimates are weighed by how complete the 3D patch is: a patch seen whole
//     (coverage 1) keeps its 3D estimate, one half seen takes half of the image's correction. The
//     image only moves what it measures: the end's centre across the axis for a standing pellet,
//     the position along the axis for a lying one. A 2D answer further from the 3D one than
//     max_shift_m is not believed.
#pragma once

#include <string>
#include <vector>

#include <binpick/hw/camera.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/perception/detect.hpp>
#include <binpick/perception/image.hpp>

namespace binpick::perception {

struct FusionOptions {
  double margin_px = 10.0;          // around the projected pellet
  double canny_low = 40.0;          // hysteresis thresholds on the Sobel gradient's magnitude
  double canny_high = 100.0;        // (3 x 3 Sobel of 8-bit grey)
  double radius_tolerance = 0.12;   // the end circle's radius within this fraction of expected
  double min_circle_support = 0.4;  // of the circle's circumference covered by edge pixels
  double line_angle_deg = 12.0;     // the base edge within this of square to the projected axis
  double min_line_support = 0.5;    // of the diameter's length in edge pixels on the line
  double max_shift_m = 0.0015;      // a 2D estimate further than this from the 3D one is ignored
};

/// What fusion did to one detection.
enum class FusionOutcome {
  kComplete,  // the scan's patch is whole (coverage 1): nothing for the image to weigh in
  kNotTried,  // outside the image, or too small there
  kNoEdge,    // no circle or base edge found in its region
  kTooFar,    // found, but further from the 3D estimate than max_shift_m
  kRefined,   // the 2D estimate was weighed in
};

struct FusionStats {
  int detections = 0;
  int complete = 0;  // left as the scan found them (coverage 1)
  int circles = 0;   // standing pellets refined by their end's circle
  int lines = 0;     // lying and slanted ones refined by a base edge
  int no_edge = 0;
  int too_far = 0;
  int not_tried = 0;
  double mean_shift_m = 0.0;  // over the refined ones
};

/// Adds one run's counts to a running total (the mean shift weighed by the refined counts).
void AddFusionStats(FusionStats& total, const FusionStats& one);

/// "of N detections W were whole (kept), R refined (C by an end circle, L by a base edge), ..."
std::string DescribeFusion(const FusionStats& stats);

/// Refines the detections of a scan with the image taken of the same pile (`camera`: where it
/// was and its calibrated intrinsics). Returns the detections in the same order, each moved (or
/// not) as the steps above say; `outcomes`, when given, gets what happened to each. An empty or
/// mismatched image leaves them as they are.
DetectResult Fuse(const DetectResult& scan, const hw::Image& image, const CameraModel& camera,
                  const hw::PelletConfig& pellet, const FusionOptions& options = {},
                  FusionStats* stats = nullptr, std::vector<FusionOutcome>* outcomes = nullptr);

}  // namespace binpick::perception

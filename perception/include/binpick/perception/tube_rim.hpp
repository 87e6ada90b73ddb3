// The tube's mouth from a laser sweep over it: the bore's edge where the rim's flat top ends,
// fitted with a circle. The sweep is taken with the arm near where it drops pellets, so the
// centre is where the arm itself would put the pellet's axis (the camera's view of the mouth,
// 200 mm above it with the wrist turned, carries more of an uncalibrated arm's error).
#pragma once

#include <string>

#include <Eigen/Core>

#include <binpick/perception/cloud.hpp>

namespace binpick::perception {

struct TubeRim {
  bool found = false;
  std::string why_not;                                    // when not found
  Eigen::Vector3d centre_Base = Eigen::Vector3d::Zero();  // on the rim's top, m
  double radius_m = 0.0;                                  // of the bore's edge
  double fit_rms_m = 0.0;                                 // of the edge points off the circle
  int edge_points = 0;                                    // of `rays`
  int rays = 0;
};

struct TubeRimOptions {
  int rays = 90;                       // directions from the first centre the edge is sought along
  double rim_band_m = 0.0006;          // points this close to the rim's height are its top
  double max_radius_error_m = 0.0004;  // the fitted bore against the configured one
  double max_fit_rms_m = 0.00015;
  int min_edge_points = 60;  // of the rays (a pellet on the rim hides part of it)
};

/// The bore's edge round `near_Base` (the mouth as the camera found it, within `search_m`): the
/// rim's top height is the commonest height (0.2 mm bins) of the points within reach of the
/// mouth (the bore, the rim and 4 mm beyond), 30 mm up or down; along each ray the innermost
/// rim-top point is the edge; a circle fitted to the edge points (twice, the second time from the
/// first fit's centre, outliers dropped) gives the centre. Never throws: a cloud that does not show
/// the rim gives found = false and why.
TubeRim FitTubeRim(const Cloud& cloud_Base, const Eigen::Vector3d& near_Base, double bore_radius_m,
                   double search_m, const TubeRimOptions& options = {});

}  // namespace binpick::perception

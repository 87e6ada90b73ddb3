// The 2D camera's share of the pick cycle: where a point of the cell appears in an image, what
// changed between two images of the boat (disturbance monitoring), and where the tube's mouth
// is (placement). OpenCV stays inside perception/src.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/camera.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/pose.hpp>

namespace binpick::perception {

/// A calibrated camera at a known pose: OpenCV's pinhole model with k1 k2 p1 p2 k3 distortion,
/// pixel centres at integer coordinates.
struct CameraModel {
  hw::CameraIntrinsics intrinsics;
  hw::Pose X_BaseCamera = hw::Pose::Identity();  // optical frame: z along the view, x right

  /// The pixel a point of the base frame appears at; nullopt behind the camera.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& p_Base) const;
  /// Where the ray through a pixel meets the horizontal plane z = plane_z_m (base frame); nullopt
  /// when it does not (the ray parallel to it or pointing away).
  std::optional<Eigen::Vector3d> OnPlane(const Eigen::Vector2d& px, double plane_z_m) const;
  /// The unit direction, in the base frame, of the ray through a pixel (from the camera's
  /// centre, X_BaseCamera's translation).
  Eigen::Vector3d Ray(const Eigen::Vector2d& px) const;
  /// Metres per pixel at a distance along the view, roughly (for sizes and tolerances).
  double PixelSizeAt(double depth_m) const { return depth_m / intrinsics.fx_px; }
};

/// The camera when the robot's TCP is at X_BaseTcp (X_FlangeTcp and X_FlangeCamera from the
/// configuration's calibration).
CameraModel CameraAt(const hw::CellConfig& config, const hw::Pose& X_BaseTcp);

// ---- What changed between two images ----------------------------------------------------------

struct ChangeOptions {
  double blur_sigma_px = 1.5;  // both images are smoothed first (sensor noise)
  int threshold = 18;          // grey levels of difference that count as change
  int min_region_px = 40;      // smaller changed blobs are noise
};

struct ChangedRegion {
  int x = 0, y = 0, width = 0, height = 0;  // bounding box, px
  int area_px = 0;
  Eigen::Vector2d centroid_px = Eigen::Vector2d::Zero();
};

struct ImageChange {
  int width = 0;                   // px
  int height = 0;                  // px
  std::vector<std::uint8_t> mask;  // 255 where changed (only the regions kept), row-major
  std::vector<ChangedRegion> regions;
  int changed_px = 0;  // in the kept regions

  /// Whether any changed pixel lies within radius_px of px.
  bool Near(const Eigen::Vector2d& px, double radius_px) const;
  /// The changed pixels within radius_px of px.
  int CountNear(const Eigen::Vector2d& px, double radius_px) const {
    return CountInRing(px, 0.0, radius_px);
  }
  /// The changed pixels at distances in [inner_px, outer_px] from px.
  int CountInRing(const Eigen::Vector2d& px, double inner_px, double outer_px) const;
};

/// Compares two images of the same view. Throws binpick::Error when their sizes differ or an
/// image is empty.
ImageChange CompareImages(const hw::Image& before, const hw::Image& after,
                          const ChangeOptions& options = {});

// ---- The tube mouth ---------------------------------------------------------------------------

struct TubeMouth {
  bool found = false;
  std::string why_not;                                    // when not found
  Eigen::Vector3d centre_Base = Eigen::Vector3d::Zero();  // m, on the mouth's plane
  double radius_m = 0.0;                                  // of the bore's edge, fitted
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  double radius_px = 0.0;
  double fit_rms_m = 0.0;  // of the edge points about the fitted circle, on the mouth's plane
  int edge_points = 0;     // used in the fit
  double offset_m = 0.0;   // from the nominal mouth, horizontal
};

struct TubeSearchOptions {
  int rays = 180;                 // edge search directions around a candidate centre
  double radius_tolerance = 0.1;  // the fitted bore radius within this fraction of the nominal
  double min_inliers = 0.6;       // of the rays, an edge on the circle
};

/// Finds the tube's mouth in an image looking down at it: the bore (dark) inside the tube's rim
/// (bright), searched within the configured uncertainty about the nominal mouth; a Hough circle
/// per candidate, then a sub-pixel edge on each of many rays from its centre, the edge points
/// moved onto the mouth's plane and a circle fitted there. Never throws on a bad image: a mouth
/// not found says why.
TubeMouth LocateTubeMouth(const hw::Image& image, const CameraModel& camera,
                          const hw::TubeConfig& tube, const TubeSearchOptions& options = {});

}  // namespace binpick::perception

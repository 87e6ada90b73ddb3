// The height map Detect builds of a cloud over the boat, its regions, and the fits of a
// pellet's end or side to a region. Internal to perception (detect.cpp is the contract).
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/cell_config.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>

namespace binpick::perception::internal {

// The height map over the boat interior, in the boat frame.
struct HeightMap {
  int w = 0;
  int h = 0;
  double cell = 0.0;
  double x0 = 0.0;  // boat-frame x, y of cell (0, 0)'s corner
  double y0 = 0.0;
  std::vector<float> z;                 // highest point per cell, NaN where none
  std::vector<Eigen::Vector3f> normal;  // unit, up; zero where unknown
  std::vector<std::uint8_t> edge;       // at a height step or beside an empty cell
  std::vector<int> label;               // region, -1 none
  std::vector<Eigen::Vector2f> xy;      // where in the cell its point is (NaN: filled, the centre)

  std::size_t Index(int u, int v) const {
    return static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
  }
  bool Inside(int u, int v) const { return u >= 0 && v >= 0 && u < w && v < h; }
  bool Valid(int u, int v) const { return Inside(u, v) && !std::isnan(z[Index(u, v)]); }
  Eigen::Vector3d Point(int u, int v) const {
    const std::size_t i = Index(u, v);
    if (std::isnan(xy[i].x()))
      return {x0 + (u + 0.5) * cell, y0 + (v + 0.5) * cell, static_cast<double>(z[i])};
    return {static_cast<double>(xy[i].x()), static_cast<double>(xy[i].y()),
            static_cast<double>(z[i])};
  }
};

/// The highest point of the cloud per cell of the boat's interior (boat frame), holes filled
/// where the neighbours agree.
HeightMap MakeHeightMap(const Cloud& cloud, const hw::BoatConfig& boat, const DetectOptions& o);
/// Each cell's normal, and the edges (height steps, cells beside empty ones).
void ComputeNormalsAndEdges(HeightMap& m, const DetectOptions& o);
/// Labels the cells by region (m.label); per region, whether it is a plane.
std::vector<bool> GrowRegions(HeightMap& m, const DetectOptions& o);

struct Region {
  std::vector<Eigen::Vector3d> points;  // boat frame
  std::vector<Eigen::Vector3d> normals;
  std::vector<Eigen::Vector3d> rim;  // cells whose neighbour outside drops away or is empty
  double top = -1.0;
};

/// The labelled regions' points, normals and rims (boat frame).
std::vector<Region> CollectRegions(const HeightMap& m, int count);

/// A flat region's pellet ends (boat frame).
std::vector<Detection> FitEnds(const Region& r, const hw::PelletConfig& pellet, double cell);
/// A curved region's pellets (one, or two end to end when `split`); `axis_guess` is the
/// normals' least direction (boat frame).
std::vector<Detection> FitSide(const HeightMap& m, const Region& r, const hw::PelletConfig& pellet,
                               const Eigen::Vector3d& axis_guess, bool split = true);

}  // namespace binpick::perception::internal

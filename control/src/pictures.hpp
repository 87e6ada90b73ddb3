// Every picture control/ draws: a scan's height map and its detections, the tube's mouth found in
// the camera's view, a calibration's worst view with its residuals, a laser profile. Drawn on
// hw::RgbPicture and written whole or not at all (hw/png.hpp); each throws binpick::Error naming
// the file when it cannot be written. The twin draws its own ground-truth views on the same
// hw::RgbPicture. Private to control/.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/camera.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/profile_scanner.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>
#include <binpick/perception/image.hpp>

namespace binpick::control::internal {

/// Heights above the boat floor (max per 0.5 mm cell, up to `max_height_m`) as an RGB PNG: blue
/// low to red high, black where the scan saw nothing.
void WriteHeightmapPng(const perception::Cloud& cloud, const hw::BoatConfig& boat,
                       const std::filesystem::path& file, double max_height_m);

/// The scan's height map seen from above with each detection drawn: its axis as a line, its
/// upper end as a circle, coloured by class (standing red, slanted green, lying blue), its rank as
/// dots.
void WriteDetectionPng(const perception::Cloud& cloud, const perception::DetectResult& r,
                       const hw::CellConfig& cfg, const std::filesystem::path& file);

/// The tube's view with the located mouth drawn over it (a white circle), grey.
void WriteTubePng(hw::Image image, const perception::TubeMouth& m,
                  const std::filesystem::path& file);

/// A calibration view dimmed, its corners as found (green crosses) and the error to where the
/// model puts them (red lines, drawn 50 times longer).
void WriteResidualPng(const hw::Image& view, const std::vector<Eigen::Vector2d>& found,
                      const std::vector<Eigen::Vector2d>& model, const std::filesystem::path& file);

/// A laser profile as a grey picture: x across the line's width at the far end, z down the
/// measuring range, 0.1 mm per pixel, a white pixel per valid point.
void WriteProfilePng(const hw::Profile& p, const hw::ScannerInfo& info,
                     const std::filesystem::path& file);

}  // namespace binpick::control::internal

// An RGB picture to draw on, for every picture binpick makes (the report's, the calibration's,
// the twin's views): pixels, dots, lines, circles, written as a PNG through hw/png.hpp (whole or
// not at all). Drawing outside the picture is clipped, never an error.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <vector>

#include <binpick/hw/camera.hpp>

namespace binpick::hw {

using Rgb = std::array<std::uint8_t, 3>;

class RgbPicture {
 public:
  /// `width_px` x `height_px`, every pixel `fill`. Throws binpick::Error for a size below 1 px.
  RgbPicture(int width_px, int height_px, Rgb fill = {0, 0, 0});
  /// A grey image as the background, each pixel divided by `divisor` (2: dimmed to half).
  static RgbPicture FromGrey(const Image& grey, int divisor = 1);

  int Width() const { return width_; }
  int Height() const { return height_; }

  /// The pixel at column u, row v (from the top left); outside: nothing.
  void Set(int u, int v, Rgb colour);
  /// The pixel of row-major index i (as in a PlanView's cells).
  void Set(std::size_t i, Rgb colour);
  /// The pixel nearest to (x, y), px.
  void Dot(double x, double y, Rgb colour);
  /// A line from (x0, y0) to (x1, y1), px: one dot per pixel of its length and both ends.
  void Line(double x0, double y0, double x1, double y1, Rgb colour);
  /// A circle about (cx, cy) of radius r, px, as `samples` dots round it.
  void Circle(double cx, double cy, double r, int samples, Rgb colour);

  const std::vector<std::uint8_t>& Pixels() const { return rgb_; }
  /// As a PNG (hw::WritePng: a temporary file renamed over the target).
  void Write(const std::filesystem::path& file) const;

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<std::uint8_t> rgb_;
};

}  // namespace binpick::hw

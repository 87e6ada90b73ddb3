#include <cmath>
#include <string>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/picture.hpp>
#include <binpick/hw/png.hpp>

namespace binpick::hw {

RgbPicture::RgbPicture(int width_px, int height_px, Rgb fill)
    : width_(width_px), height_(height_px) {
  if (width_px < 1 || height_px < 1)
    throw Error("a picture of " + std::to_string(width_px) + " x " + std::to_string(height_px) +
                " px");
  rgb_.resize(static_cast<std::size_t>(width_px) * static_cast<std::size_t>(height_px) * 3);
  for (std::size_t i = 0; i < rgb_.size(); i += 3)
    for (std::size_t k = 0; k < 3; ++k) rgb_[i + k] = fill[k];
}

RgbPicture RgbPicture::FromGrey(const Image& grey, int divisor) {
  RgbPicture p(grey.width, grey.height);
  const int d = divisor < 1 ? 1 : divisor;
  for (std::size_t i = 0; i < grey.pixels.size() && 3 * i < p.rgb_.size(); ++i)
    p.rgb_[3 * i] = p.rgb_[3 * i + 1] = p.rgb_[3 * i + 2] =
        static_cast<std::uint8_t>(grey.pixels[i] / d);
  return p;
}

void RgbPicture::Set(int u, int v, Rgb colour) {
  if (u < 0 || v < 0 || u >= width_ || v >= height_) return;
  Set(static_cast<std::size_t>(v) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(u),
      colour);
}

void RgbPicture::Set(std::size_t i, Rgb colour) {
  if (3 * i + 2 >= rgb_.size()) return;
  for (std::size_t k = 0; k < 3; ++k) rgb_[3 * i + k] = colour[k];
}

void RgbPicture::Dot(double x, double y, Rgb colour) {
  if (!std::isfinite(x) || !std::isfinite(y)) return;
  const double xr = std::round(x), yr = std::round(y);
  if (xr < 0 || yr < 0 || xr >= width_ || yr >= height_) return;
  Set(static_cast<int>(xr), static_cast<int>(yr), colour);
}

void RgbPicture::Line(double x0, double y0, double x1, double y1, Rgb colour) {
  const double length = std::hypot(x1 - x0, y1 - y0);
  if (!std::isfinite(length)) return;
  // At most the picture's diagonal of dots: a line far outside costs no more than one across it.
  const double most = std::hypot(width_, height_) * 4 + 1;
  const int steps = static_cast<int>(std::min(length, most)) + 1;
  for (int s = 0; s <= steps; ++s)
    Dot(x0 + (x1 - x0) * s / steps, y0 + (y1 - y0) * s / steps, colour);
}

void RgbPicture::Circle(double cx, double cy, double r, int samples, Rgb colour) {
  for (int k = 0; k < samples; ++k) {
    const double t = 2 * M_PI * k / samples;
    Dot(cx + r * std::cos(t), cy + r * std::sin(t), colour);
  }
}

void RgbPicture::Write(const std::filesystem::path& file) const {
  WritePng(file, rgb_, width_, height_, 3);
}

}  // namespace binpick::hw

// The one place binpick reads and writes PNG pictures (lodepng). A write goes to a temporary file
// beside the target, every byte, the sync and the close checked, then renamed over it: a picture
// is there whole or not at all. A target that is not a regular file (a device) is written
// directly. Failures throw binpick::Error naming the file and why.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <binpick/hw/camera.hpp>

namespace binpick::hw {

/// 8-bit pixels, row by row from the top: 1 channel (grey) or 3 (RGB).
void WritePng(const std::filesystem::path& file, const std::vector<std::uint8_t>& pixels,
              int width_px, int height_px, int channels);
/// The same picture as PNG bytes in memory (for a web page); `what` names it in an error.
std::string EncodePng(const std::vector<std::uint8_t>& pixels, int width_px, int height_px,
                      int channels, const std::string& what = "a picture");
/// A camera image (8-bit mono) as a grey PNG.
void WriteGreyPng(const Image& image, const std::filesystem::path& file);
/// A PNG read as 8-bit grey (colour converted).
Image ReadGreyPng(const std::filesystem::path& file);

}  // namespace binpick::hw

#include <cstdio>
#include <string>

#include <lodepng.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/png.hpp>

namespace binpick::hw {

std::string EncodePng(const std::vector<std::uint8_t>& pixels, int width_px, int height_px,
                      int channels, const std::string& what) {
  if (width_px <= 0 || height_px <= 0 || (channels != 1 && channels != 3) ||
      pixels.size() != static_cast<std::size_t>(width_px) * static_cast<std::size_t>(height_px) *
                           static_cast<std::size_t>(channels))
    throw Error("cannot write " + what + ": " + std::to_string(pixels.size()) +
                " bytes are not a " + std::to_string(width_px) + " x " + std::to_string(height_px) +
                " picture of " + std::to_string(channels) + " channel(s)");
  std::vector<unsigned char> png;
  const unsigned e =
      lodepng::encode(png, pixels, static_cast<unsigned>(width_px),
                      static_cast<unsigned>(height_px), channels == 1 ? LCT_GREY : LCT_RGB, 8);
  if (e) throw Error("cannot write " + what + ": " + lodepng_error_text(e));
  return std::string(reinterpret_cast<const char*>(png.data()), png.size());
}

void WritePng(const std::filesystem::path& file, const std::vector<std::uint8_t>& pixels,
              int width_px, int height_px, int channels) {
  WriteFileWhole(file, EncodePng(pixels, width_px, height_px, channels, file.string()));
}

void WriteGreyPng(const Image& image, const std::filesystem::path& file) {
  WritePng(file, image.pixels, image.width, image.height, 1);
}

Image ReadGreyPng(const std::filesystem::path& file) {
  // A picture file of the project is at most a few MB; 256 MB is past any camera's frame.
  const std::string bytes = ReadRegularFile(file, 256u << 20);
  std::vector<unsigned char> pixels;
  unsigned w = 0, h = 0;
  const unsigned e =
      lodepng::decode(pixels, w, h, reinterpret_cast<const unsigned char*>(bytes.data()),
                      bytes.size(), LCT_GREY, 8);
  if (e) throw Error(file.string() + ": " + lodepng_error_text(e));
  Image image;
  image.width = static_cast<int>(w);
  image.height = static_cast<int>(h);
  image.pixels.assign(pixels.begin(), pixels.end());
  return image;
}

}  // namespace binpick::hw

// The drawing surface of every picture (hw/picture.hpp): pixels where asked, clipped at the
// border, lines that reach both ends, a dimmed grey background.
#include <cmath>

#include <gtest/gtest.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/picture.hpp>

namespace binpick::hw {
namespace {

Rgb At(const RgbPicture& p, int u, int v) {
  const std::size_t i = 3 * (static_cast<std::size_t>(v) * p.Width() + u);
  return {p.Pixels()[i], p.Pixels()[i + 1], p.Pixels()[i + 2]};
}

int Count(const RgbPicture& p, const Rgb& c) {
  int n = 0;
  for (int v = 0; v < p.Height(); ++v)
    for (int u = 0; u < p.Width(); ++u) n += At(p, u, v) == c;
  return n;
}

TEST(RgbPicture, FillsAndSetsAndClipsAtTheBorder) {
  RgbPicture p(4, 3, {1, 2, 3});
  EXPECT_EQ(Count(p, {1, 2, 3}), 12);
  p.Set(3, 2, {9, 9, 9});
  p.Set(-1, 0, {7, 7, 7});
  p.Set(4, 0, {7, 7, 7});
  p.Set(0, 3, {7, 7, 7});
  p.Set(std::size_t{12}, {7, 7, 7});
  p.Dot(1e300, 0, {7, 7, 7});
  p.Dot(std::nan(""), 0, {7, 7, 7});
  EXPECT_EQ(At(p, 3, 2), (Rgb{9, 9, 9}));
  EXPECT_EQ(Count(p, {7, 7, 7}), 0);
  p.Dot(0.4, 1.6, {5, 5, 5});
  EXPECT_EQ(At(p, 0, 2), (Rgb{5, 5, 5}));
}

TEST(RgbPicture, ALineCoversEveryPixelBetweenItsEndsAndALineFarOutsideCostsLittle) {
  RgbPicture p(20, 5);
  p.Line(2, 2, 17, 2, {255, 0, 0});
  for (int u = 2; u <= 17; ++u) EXPECT_EQ(At(p, u, 2), (Rgb{255, 0, 0})) << u;
  EXPECT_EQ(Count(p, {255, 0, 0}), 16);
  p.Line(0, 0, 1e12, 1e12, {0, 255, 0});  // bounded: returns at once
  EXPECT_EQ(At(p, 0, 0), (Rgb{0, 255, 0}));
  p.Circle(10, 2, 2, 64, {0, 0, 255});
  EXPECT_EQ(At(p, 12, 2), (Rgb{0, 0, 255}));
  EXPECT_EQ(At(p, 10, 0), (Rgb{0, 0, 255}));
}

TEST(RgbPicture, AGreyBackgroundIsDimmedByItsDivisorAndAnEmptyPictureIsRefused) {
  Image grey;
  grey.width = 2;
  grey.height = 1;
  grey.pixels = {200, 51};
  const RgbPicture p = RgbPicture::FromGrey(grey, 2);
  EXPECT_EQ(At(p, 0, 0), (Rgb{100, 100, 100}));
  EXPECT_EQ(At(p, 1, 0), (Rgb{25, 25, 25}));
  EXPECT_THROW(RgbPicture(0, 5), Error);
}

}  // namespace
}  // namespace binpick::hw

#include "pictures.hpp"

#include <algorithm>
#include <cmath>

#include <binpick/hw/picture.hpp>
#include <binpick/hw/png.hpp>
#include <binpick/hw/pose.hpp>

namespace binpick::control::internal {

void WriteHeightmapPng(const perception::Cloud& cloud, const hw::BoatConfig& boat,
                       const std::filesystem::path& file, double max_height_m) {
  const perception::PlanView view = perception::MakePlanView(cloud, boat, 0.0005, 0.01);
  const std::vector<float>& height = view.height_m;
  hw::RgbPicture picture(view.width, view.height);
  for (std::size_t i = 0; i < height.size(); ++i) {
    if (!std::isfinite(height[i])) continue;
    const double s = std::clamp(static_cast<double>(height[i]) / max_height_m, 0.0, 1.0);
    // Blue - cyan - green - yellow - red.
    const double r = std::clamp(4.0 * s - 2.0, 0.0, 1.0);
    const double g = s < 0.75 ? std::clamp(4.0 * s, 0.0, 1.0) : std::clamp(4.0 - 4.0 * s, 0.0, 1.0);
    const double b = std::clamp(2.0 - 4.0 * s, 0.0, 1.0);
    picture.Set(i, {static_cast<std::uint8_t>(255 * r), static_cast<std::uint8_t>(255 * g),
                    static_cast<std::uint8_t>(255 * b)});
  }
  picture.Write(file);
}

void WriteDetectionPng(const perception::Cloud& cloud, const perception::DetectResult& r,
                       const hw::CellConfig& cfg, const std::filesystem::path& file) {
  const perception::PlanView view = perception::MakePlanView(cloud, cfg.boat, 0.0004, 0.0);
  const std::vector<float>& height = view.height_m;
  hw::RgbPicture picture(view.width, view.height);
  for (std::size_t i = 0; i < height.size(); ++i) {
    if (std::isnan(height[i])) continue;
    const auto g = static_cast<std::uint8_t>(40 + 200 * std::clamp(height[i] / 0.045f, 0.0f, 1.0f));
    picture.Set(i, {g, g, g});
  }
  const auto plot = [&](const Eigen::Vector3d& p_Base, const hw::Rgb& colour) {
    int u = 0;
    int v = 0;
    if (view.PixelOf(p_Base, &u, &v)) picture.Set(u, v, colour);
  };
  const double radius = cfg.pellet.diameter_m / 2;
  const double half = cfg.pellet.length_m / 2;
  for (const perception::Detection& d : r.detections) {
    const hw::Rgb colour = d.posture == perception::PelletPosture::kStanding ? hw::Rgb{255, 40, 40}
                           : d.posture == perception::PelletPosture::kSlanted
                               ? hw::Rgb{40, 230, 40}
                               : hw::Rgb{60, 120, 255};
    // The axis, end to end.
    for (int k = -50; k <= 50; ++k) plot(d.centre_Base + (k / 50.0) * half * d.axis_Base, colour);
    // The upper end's rim.
    const Eigen::Vector3d a = d.axis_Base;
    const Eigen::Vector3d e1 = a.unitOrthogonal();
    const Eigen::Vector3d e2 = a.cross(e1);
    for (int k = 0; k < 120; ++k) {
      const double t = 2 * hw::kPi * k / 120.0;
      plot(d.centre_Base + half * a + radius * (std::cos(t) * e1 + std::sin(t) * e2), colour);
    }
    // The rank: that many dots beside the centre for the first five, one white dot for the rest.
    int u0 = 0;
    int v0 = 0;
    if (!view.PixelOf(d.centre_Base, &u0, &v0)) continue;
    const int dots = d.rank <= 5 ? d.rank : 1;
    for (int k = 0; k < dots; ++k) {
      for (int du = 0; du < 3; ++du)
        for (int dv = 0; dv < 3; ++dv)
          picture.Set(u0 - 4 * dots + 8 * k + du, v0 + dv, {255, 255, 255});
    }
  }
  picture.Write(file);
}

void WriteTubePng(hw::Image image, const perception::TubeMouth& m,
                  const std::filesystem::path& file) {
  if (m.found) {
    for (int k = 0; k < 720; ++k) {
      const double t = 2 * M_PI * k / 720;
      const int u = static_cast<int>(std::lround(m.centre_px.x() + m.radius_px * std::cos(t)));
      const int v = static_cast<int>(std::lround(m.centre_px.y() + m.radius_px * std::sin(t)));
      if (u >= 0 && v >= 0 && u < image.width && v < image.height)
        image.pixels[static_cast<std::size_t>(v * image.width + u)] = 255;
    }
  }
  hw::WriteGreyPng(image, file);
}

void WriteResidualPng(const hw::Image& view, const std::vector<Eigen::Vector2d>& found,
                      const std::vector<Eigen::Vector2d>& model,
                      const std::filesystem::path& file) {
  hw::RgbPicture picture = hw::RgbPicture::FromGrey(view, 2);
  const hw::Rgb red{255, 40, 0};
  const hw::Rgb green{40, 255, 0};
  for (std::size_t k = 0; k < found.size() && k < model.size(); ++k) {
    const Eigen::Vector2d tip = found[k] + (model[k] - found[k]) * 50.0;
    picture.Line(found[k].x(), found[k].y(), tip.x(), tip.y(), red);
    picture.Line(found[k].x() - 4, found[k].y(), found[k].x() + 4, found[k].y(), green);
    picture.Line(found[k].x(), found[k].y() - 4, found[k].x(), found[k].y() + 4, green);
  }
  picture.Write(file);
}

void WriteProfilePng(const hw::Profile& p, const hw::ScannerInfo& info,
                     const std::filesystem::path& file) {
  const double px_m = 1e-4;
  const double half_m = 0.5 * info.line_width_far_m * 1.1;
  const int w = static_cast<int>(std::ceil(2 * half_m / px_m));
  const int h = static_cast<int>(std::ceil((info.range_max_m - info.range_min_m) / px_m)) + 1;
  hw::Image image;
  image.width = w;
  image.height = h;
  image.pixels.assign(static_cast<std::size_t>(w) * h, 0);
  for (const hw::ProfilePoint& q : p.points) {
    if (!q.Valid()) continue;
    const int u = static_cast<int>((q.x_m + half_m) / px_m);
    const int v = static_cast<int>((q.z_m - info.range_min_m) / px_m);
    if (u >= 0 && v >= 0 && u < w && v < h) image.pixels[static_cast<std::size_t>(v) * w + u] = 255;
  }
  hw::WriteGreyPng(image, file);
}

}  // namespace binpick::control::internal

#include "twin_output.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>

#include <lodepng.h>

#include <binpick/hw/errors.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/detect.hpp>

namespace binpick::control::internal {

namespace {
// A progress line every 0.1 s simulated while a pile settles.
std::function<void(double, double)> SettlingProgress(std::ostream& err) {
  return [&err](double t_s, double fastest_mps) {
    char line[120];
    std::snprintf(line, sizeof line, "settling: %.1f s simulated, fastest pellet %.1f mm/s\n", t_s,
                  fastest_mps * 1e3);
    err << line << std::flush;
  };
}
}  // namespace

std::filesystem::path PrepareOutputFolder(const std::string& folder) {
  const std::filesystem::path out(folder);
  std::error_code error;
  std::filesystem::create_directories(out, error);
  const std::filesystem::path probe = out / ".binpick_write_test";
  if (error || !std::ofstream(probe)) {
    throw binpick::Error("cannot write to the output folder '" + out.string() +
                         "': " + (error ? error.message() : std::string("permission denied")));
  }
  std::filesystem::remove(probe, error);
  return out;
}

void WriteText(const std::filesystem::path& file, const std::string& text) {
  std::ofstream f(file);
  f << text;
  f.close();  // a failure to flush (disk full) shows only here
  if (!f) throw binpick::Error("cannot write " + file.string());
}

nlohmann::json TruthJson(const twin::CellWorld& world, const std::vector<twin::PelletTruth>& truths,
                         const hw::CellConfig& cfg, std::uint64_t seed, int pellets, int layers) {
  nlohmann::json list = nlohmann::json::array();
  for (const twin::PelletTruth& t : truths) {
    const Eigen::Vector3d p = t.X_BasePellet.translation() * 1e3;
    const Eigen::Vector3d axis = t.X_BasePellet.linear().col(2);
    list.push_back({
        {"id", t.id},
        {"position_mm", {p.x(), p.y(), p.z()}},
        {"axis", {axis.x(), axis.y(), axis.z()}},
        {"class", std::string(twin::ToString(t.pellet_class))},
        {"visible_fraction", t.visible_fraction},
        {"inside_boat", t.inside_boat},
    });
  }
  return {
      {"frame", "robot base (X_BasePellet); axis is the pellet's z axis, either sign"},
      {"config", cfg.source.string()},
      {"seed", seed},
      {"pellets_requested", pellets},
      {"layers", layers},
      {"settled", world.Settled()},
      {"settle_time_s", world.SettleTime()},
      {"max_speed_mm_s", world.MaxPelletSpeed() * 1e3},
      {"max_penetration_mm", world.SettlePenetration() * 1e3},
      {"pellet",
       {{"diameter_mm", cfg.pellet.diameter_m * 1e3}, {"length_mm", cfg.pellet.length_m * 1e3}}},
      {"pellets", list},
  };
}

void AddPileOptions(CLI::App& command, PileArgs& args, const std::string& seed_help) {
  args.config = hw::DefaultConfigPath().string();
  command.add_option("--config", args.config, "cell configuration")->capture_default_str();
  command.add_option("--pellets", args.pellets, "how many pellets")
      ->check(CLI::Range(1, twin::kMaxPellets))
      ->capture_default_str();
  command.add_option("--seed", args.seed, seed_help)->capture_default_str();
  command.add_option("--layers", args.layers, "levels the pellets fall from (1 to 3)")
      ->check(CLI::Range(1, 3))
      ->capture_default_str();
}

twin::CellWorld MakePile(const hw::CellConfig& cfg, const PileArgs& args, std::ostream& err) {
  twin::PileOptions pile;
  pile.pellets = args.pellets;
  pile.seed = args.seed;
  pile.layers = args.layers;
  pile.progress = SettlingProgress(err);
  twin::CellWorld world = twin::CellWorld::DropPile(cfg, pile);
  if (!world.Settled()) {
    err << "warning: the pile did not settle within " << pile.max_settle_time_s
        << " s simulated (fastest pellet " << world.MaxPelletSpeed() * 1e3
        << " mm/s); ground_truth.json says \"settled\": false\n";
  }
  return world;
}

// The scan's height map with each detection drawn: its axis as a line, its end as a circle,
// coloured by class (standing red, slanted green, lying blue), and its rank as dots.
void WriteDetectionPng(const perception::Cloud& cloud, const perception::DetectResult& r,
                       const hw::CellConfig& cfg, const std::filesystem::path& file) {
  const perception::PlanView view = perception::MakePlanView(cloud, cfg.boat, 0.0004, 0.0);
  const std::vector<float>& height = view.height_m;
  const int w = view.width;
  const int h = view.height;
  auto to_pixel = [&](const Eigen::Vector3d& p_Base, int* u, int* v) {
    return view.PixelOf(p_Base, u, v);
  };
  std::vector<unsigned char> rgb(height.size() * 3, 0);
  for (std::size_t i = 0; i < height.size(); ++i) {
    if (std::isnan(height[i])) continue;
    const auto g =
        static_cast<unsigned char>(40 + 200 * std::clamp(height[i] / 0.045f, 0.0f, 1.0f));
    rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = g;
  }
  auto plot = [&](int u, int v, const std::array<unsigned char, 3>& c) {
    if (u < 0 || v < 0 || u >= w || v >= h) return;
    const std::size_t i =
        static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
    std::copy(c.begin(), c.end(), rgb.begin() + static_cast<std::ptrdiff_t>(3 * i));
  };
  const double radius = cfg.pellet.diameter_m / 2;
  const double half = cfg.pellet.length_m / 2;
  for (const perception::Detection& d : r.detections) {
    const std::array<unsigned char, 3> colour = d.posture == perception::PelletPosture::kStanding
                                                    ? std::array<unsigned char, 3>{255, 40, 40}
                                                : d.posture == perception::PelletPosture::kSlanted
                                                    ? std::array<unsigned char, 3>{40, 230, 40}
                                                    : std::array<unsigned char, 3>{60, 120, 255};
    // The axis, end to end.
    for (int k = -50; k <= 50; ++k) {
      int u = 0;
      int v = 0;
      if (to_pixel(d.centre_Base + (k / 50.0) * half * d.axis_Base, &u, &v)) plot(u, v, colour);
    }
    // The upper end's rim.
    const Eigen::Vector3d a = d.axis_Base;
    const Eigen::Vector3d e1 = a.unitOrthogonal();
    const Eigen::Vector3d e2 = a.cross(e1);
    for (int k = 0; k < 120; ++k) {
      const double t = 2 * hw::kPi * k / 120.0;
      int u = 0;
      int v = 0;
      if (to_pixel(d.centre_Base + half * a + radius * (std::cos(t) * e1 + std::sin(t) * e2), &u,
                   &v))
        plot(u, v, colour);
    }
    // The rank: that many dots beside the centre for the first five, one white dot for the rest.
    int u0 = 0;
    int v0 = 0;
    if (!to_pixel(d.centre_Base, &u0, &v0)) continue;
    const int dots = d.rank <= 5 ? d.rank : 1;
    for (int k = 0; k < dots; ++k) {
      for (int du = 0; du < 3; ++du)
        for (int dv = 0; dv < 3; ++dv) plot(u0 - 4 * dots + 8 * k + du, v0 + dv, {255, 255, 255});
    }
  }
  const unsigned error = lodepng_encode24_file(file.c_str(), rgb.data(), static_cast<unsigned>(w),
                                               static_cast<unsigned>(h));
  if (error) throw Error("cannot write " + file.string() + ": " + lodepng_error_text(error));
}

}  // namespace binpick::control::internal

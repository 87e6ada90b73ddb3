#include "twin_cell.hpp"

#include <cmath>
#include <random>

namespace binpick::control::internal {

namespace {

twin::LaserOptions Laser(const hw::CellConfig& cfg, std::uint64_t seed) {
  twin::LaserOptions laser = twin::LaserOptions::ForModel(cfg.scanner.model);
  laser.seed = seed;
  return laser;
}

twin::CameraOptions Camera(std::uint64_t seed) {
  twin::CameraOptions options;
  options.seed = seed;
  return options;
}

}  // namespace

TwinCell::TwinCell(const hw::CellConfig& wc, twin::CellWorld w, std::uint64_t seed)
    : world_config(wc),
      world(std::move(w)),
      robot(world_config, world),
      scanner(world_config, world, robot, Laser(world_config, seed)),
      camera(world_config, world, Camera(seed)) {}

TwinCell::~TwinCell() {
  for (hw::Device* d : std::initializer_list<hw::Device*>{&camera, &scanner, &robot}) {
    if (d->IsActive()) d->Deactivate();
  }
}

std::unique_ptr<TwinCell> TwinCell::Make(const hw::CellConfig& config, const TwinCellOptions& o,
                                         std::ostream& err) {
  hw::CellConfig truth = config;
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();
  if (o.tube_offset_m) {
    offset = *o.tube_offset_m;
  } else {
    // A seeded point in the disc of 70 % of the uncertainty (its own stream, not the pile's).
    std::mt19937_64 rng(o.pile.seed * 0x9e3779b97f4a7c15ULL + 17);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double r = 0.7 * config.tube.mouth_uncertainty_m * std::sqrt(u(rng));
    const double phi = 2 * M_PI * u(rng);
    offset = Eigen::Vector2d(r * std::cos(phi), r * std::sin(phi));
  }
  truth.tube.X_BaseTube.translation().head<2>() += offset;
  twin::CellWorld world = MakePile(truth, o.pile, err);
  std::unique_ptr<TwinCell> cell(new TwinCell(truth, std::move(world), o.pile.seed));
  cell->tube_offset_m = offset;
  for (hw::Device* d :
       std::initializer_list<hw::Device*>{&cell->robot, &cell->scanner, &cell->camera}) {
    d->Configure();
    d->Activate();
  }
  return cell;
}

}  // namespace binpick::control::internal

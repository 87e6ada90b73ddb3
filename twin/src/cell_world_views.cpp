// What a CellWorld shows of itself: where each pellet is, the ground truth, and its pictures.
#include <algorithm>
#include <cmath>
#include <vector>

#include <binpick/hw/picture.hpp>
#include <binpick/hw/png.hpp>

#include "cell_layout.hpp"
#include "cell_world_impl.hpp"
#include "offscreen_renderer.hpp"

namespace binpick::twin {

using namespace internal;

PelletLocation CellWorld::Location(int id) const {
  const Impl& w = *impl_;
  if (id == w.held) return PelletLocation::kHeld;
  const Eigen::Vector3d c = PelletPose(id).translation();
  const hw::BoatConfig& boat = w.config.boat;
  const Eigen::Vector3d p_Boat = boat.X_BaseBoat.inverse() * c;
  if (std::abs(p_Boat.x()) <= boat.interior_length_m / 2 &&
      std::abs(p_Boat.y()) <= boat.interior_width_m / 2 && p_Boat.z() > -0.001) {
    return PelletLocation::kBoat;
  }
  const hw::TubeConfig& tube = w.config.tube;
  const Eigen::Vector3d p_Tube = tube.X_BaseTube.inverse() * c;
  if (std::hypot(p_Tube.x(), p_Tube.y()) <= tube.inner_diameter_m / 2 && p_Tube.z() <= 0.0 &&
      p_Tube.z() >= -tube.length_m) {
    return PelletLocation::kTube;
  }
  // Resting on the mouth (across it, or jammed with its lower end in the bore): the centre over
  // the bore and no higher than a pellet lying or standing on the rim.
  if (std::hypot(p_Tube.x(), p_Tube.y()) <= tube.inner_diameter_m / 2 && p_Tube.z() > 0.0 &&
      p_Tube.z() <= PelletHalfDiagonal(w.config.pellet) + 0.001 &&
      w.Speed(w.pellets[static_cast<std::size_t>(id)]) < 0.05) {  // not falling through it
    return PelletLocation::kMouth;
  }
  const double collector_top = -tube.length_m - kCollectorGap;
  if (std::abs(p_Tube.x()) <= kCollectorWidth / 2 && std::abs(p_Tube.y()) <= kCollectorWidth / 2 &&
      p_Tube.z() <= collector_top && p_Tube.z() >= collector_top - kCollectorDepth) {
    return PelletLocation::kCollector;
  }
  return PelletLocation::kLost;
}

std::vector<PelletTruth> CellWorld::Truth() const {
  const mjModel* m = impl_->model.get();
  const mjData* d = impl_->data.get();
  const hw::PelletConfig& pellet = impl_->config.pellet;
  const double r = pellet.diameter_m / 2;
  const double h = pellet.length_m / 2;
  std::array<mjtByte, mjNGROUP> groups{};
  groups[kPelletGroup] = 1;
  const mjtNum up[3] = {0, 0, 1};

  std::vector<PelletTruth> out;
  for (int i = 0; i < PelletCount(); ++i) {
    PelletTruth truth;
    truth.id = i;
    truth.X_BasePellet = PelletPose(i);
    const Eigen::Matrix3d& R = truth.X_BasePellet.linear();
    const Eigen::Vector3d c = truth.X_BasePellet.translation();
    truth.pellet_class = hw::PostureOfAxis(R.col(2));
    truth.location = Location(i);
    truth.inside_boat = truth.location == PelletLocation::kBoat;

    // Visible fraction: sample the surface, weight each sample by its area projected on the
    // horizontal plane, and cast a ray straight up from it past the pellet itself.
    double total = 0.0;
    double visible = 0.0;
    auto sample = [&](const Eigen::Vector3d& p_Pellet, const Eigen::Vector3d& n_Pellet,
                      double area) {
      const Eigen::Vector3d n = R * n_Pellet;
      const double weight = area * n.z();
      if (weight <= 0.0) return;
      const Eigen::Vector3d start = c + R * p_Pellet + 1e-5 * n;
      const mjtNum pnt[3] = {start.x(), start.y(), start.z()};
      int hit = -1;
      const double distance = mj_ray(m, d, pnt, up, groups.data(), 0,
                                     impl_->pellets[static_cast<std::size_t>(i)].body, &hit);
      total += weight;
      if (distance < 0.0) visible += weight;
    };
    constexpr int kRings = 6;
    constexpr int kAround = 24;
    constexpr int kAlong = 16;              // about 1 mm apart: a 1 mm strip left uncovered counts
    for (const double end : {-1.0, 1.0}) {  // the two flat ends: rings of equal area
      for (int ring = 0; ring < kRings; ++ring) {
        const double radius = r * std::sqrt((ring + 0.5) / kRings);
        for (int k = 0; k < kAround; ++k) {
          const double phi = 2 * hw::kPi * (k + 0.5 * ring) / kAround;
          sample({radius * std::cos(phi), radius * std::sin(phi), end * h}, {0, 0, end},
                 hw::kPi * r * r / (kRings * kAround));
        }
      }
    }
    for (int k = 0; k < kAround; ++k) {  // the curved side
      const double phi = 2 * hw::kPi * (k + 0.5) / kAround;
      const Eigen::Vector3d n(std::cos(phi), std::sin(phi), 0);
      for (int j = 0; j < kAlong; ++j) {
        const double z = -h + 2 * h * (j + 0.5) / kAlong;
        sample({r * n.x(), r * n.y(), z}, n, 2 * hw::kPi * r * 2 * h / (kAround * kAlong));
      }
    }
    truth.visible_fraction = total > 0.0 ? visible / total : 0.0;
    out.push_back(truth);
  }
  return out;
}

void CellWorld::WriteTopViewPng(const std::filesystem::path& file, double pixel_m) const {
  if (!(pixel_m >= 1e-5 && pixel_m <= 0.01)) {
    throw Error("twin: top view pixel size must be 0.01 to 10 mm, got " +
                std::to_string(pixel_m * 1e3) + " mm");
  }
  const mjModel* m = impl_->model.get();
  const mjData* d = impl_->data.get();
  const hw::BoatConfig& boat = impl_->config.boat;
  const double t = boat.wall_thickness_m;
  const double half_x = boat.interior_length_m / 2 + t;
  const double half_y = boat.interior_width_m / 2 + t;
  const int width = static_cast<int>(std::ceil(2 * half_x / pixel_m));
  const int height = static_cast<int>(std::ceil(2 * half_y / pixel_m));
  const double top_z = boat.wall_height_m + 0.2;  // rays start this far above the boat floor
  const double range_z = boat.wall_height_m + 0.02;
  const Eigen::Vector3d down = boat.X_BaseBoat.linear() * Eigen::Vector3d(0, 0, -1);
  const mjtNum vec[3] = {down.x(), down.y(), down.z()};
  std::vector<int> pellet_of_body(static_cast<std::size_t>(m->nbody), -1);
  for (int i = 0; i < PelletCount(); ++i) {
    pellet_of_body[static_cast<std::size_t>(impl_->pellets[static_cast<std::size_t>(i)].body)] = i;
  }
  std::vector<PelletClass> classes;
  for (int i = 0; i < PelletCount(); ++i)
    classes.push_back(hw::PostureOfAxis(PelletPose(i).linear().col(2)));

  std::array<mjtByte, mjNGROUP> visible_groups{};
  visible_groups.fill(1);
  visible_groups[kCollisionOnlyGroup] = 0;
  visible_groups[kRobotGroup] = 0;  // the boat, not the arm over it
  hw::RgbPicture picture(width, height, {255, 255, 255});
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      // Image x to the right along boat +x, image rows downwards along boat -y: a plan view.
      const Eigen::Vector3d p_Boat(-half_x + (col + 0.5) * pixel_m, half_y - (row + 0.5) * pixel_m,
                                   top_z);
      const Eigen::Vector3d p = boat.X_BaseBoat * p_Boat;
      const mjtNum pnt[3] = {p.x(), p.y(), p.z()};
      int geom = -1;
      const double distance = mj_ray(m, d, pnt, vec, visible_groups.data(), 1, -1, &geom);
      if (distance < 0 || geom < 0) continue;  // nothing: white
      const double z = top_z - distance;       // height above the boat floor
      const double shade = std::clamp(0.35 + 0.65 * z / range_z, 0.0, 1.0);
      const int pellet = pellet_of_body[static_cast<std::size_t>(m->geom_bodyid[geom])];
      Eigen::Vector3d colour(0.55, 0.57, 0.6);  // boat and table
      if (pellet >= 0) {
        switch (classes[static_cast<std::size_t>(pellet)]) {
          case PelletClass::kStanding:
            colour = {0.9, 0.15, 0.1};
            break;
          case PelletClass::kSlanted:
            colour = {0.1, 0.75, 0.2};
            break;
          case PelletClass::kLying:
            colour = {0.15, 0.35, 0.95};
            break;
        }
      }
      hw::Rgb px{};
      for (int k = 0; k < 3; ++k)
        px[static_cast<std::size_t>(k)] =
            static_cast<std::uint8_t>(std::lround(255.0 * shade * colour[k]));
      picture.Set(col, row, px);
    }
  }
  picture.Write(file);
}

void CellWorld::WriteOverviewPng(const std::filesystem::path& file, int width_px,
                                 int height_px) const {
  mjModel* m = impl_->model.get();
  internal::OffscreenRenderer renderer(m, width_px, height_px);
  mjvCamera camera;
  mjv_defaultCamera(&camera);
  camera.type = mjCAMERA_FREE;
  const Eigen::Vector3d boat = impl_->config.boat.X_BaseBoat.translation();
  for (int k = 0; k < 3; ++k) camera.lookat[k] = boat[k];
  camera.lookat[2] += 0.02;
  camera.distance = 0.75;
  camera.azimuth = 200;
  camera.elevation = -55;
  mjvOption option;
  mjv_defaultOption(&option);
  for (int g = 0; g < mjNGROUP; ++g) option.geomgroup[g] = 1;
  option.geomgroup[kCollisionOnlyGroup] = 0;
  // mjv_updateScene reads the data but changes nothing in it.
  const internal::RgbImage image =
      renderer.Render(m, const_cast<mjData*>(impl_->data.get()), camera, option);
  hw::WritePng(file, image.rgb, image.width, image.height, 3);
}

}  // namespace binpick::twin

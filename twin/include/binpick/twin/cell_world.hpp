// The cell's physical world in MuJoCo: the boat on its table and the pellets in it.
//
// The scene is generated from the cell configuration (boat pose and size, pellet size and
// density), so that the twin and the configuration cannot disagree about dimensions. Positions
// are in the robot base frame, which is MuJoCo's world frame. MuJoCo's headers stay in
// twin/src.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/pose.hpp>

namespace binpick::twin {

/// How a pellet lies, by the angle between its axis and the vertical (either way up).
enum class PelletClass { kStanding, kLying, kSlanted };

std::string_view ToString(PelletClass c);

/// Standing below this axis angle from the vertical, lying above 90 deg minus it.
inline constexpr double kClassToleranceRad = 15.0 * 3.14159265358979323846 / 180.0;

/// The class of a pellet whose axis (unit, either sign) is axis_Base.
PelletClass ClassifyAxis(const Eigen::Vector3d& axis_Base);

/// Ground truth of one pellet.
struct PelletTruth {
  int id = 0;
  hw::Pose X_BasePellet;  // centre of the cylinder; its z axis is the pellet axis
  PelletClass pellet_class = PelletClass::kLying;
  /// Of the pellet's surface as seen from straight above (its area projected on the horizontal
  /// plane), the fraction that no other pellet covers, in [0, 1].
  double visible_fraction = 0.0;
  bool inside_boat = true;  // the centre lies inside the boat interior
};

/// The most pellets a pile may have. MuJoCo 2.2 preallocates contact and constraint buffers
/// (and njmax x njmax matrices) that grow with the square of the pile: a 100-pellet pile peaks
/// at about 430 MB resident; larger piles are allowed up to this bound but not yet measured.
inline constexpr int kMaxPellets = 300;

/// What to pile: N pellets dropped at once from `layers` levels above the boat floor (more
/// levels when a level's grid cannot hold its share); a level lands as a layer when there are
/// enough pellets to cover the floor.
struct PileOptions {
  int pellets = 30;  // 1 to kMaxPellets
  std::uint64_t seed = 1;
  int layers = 2;                  // 1..3
  double settle_speed_mps = 1e-3;  // m/s: the pile has settled when every pellet is slower
  double max_settle_time_s = 5.0;  // s simulated before giving up (SettleTime() then says so)
  /// Called about every 0.1 s of simulated time while the pile settles: (simulated time s,
  /// fastest pellet m/s). For progress lines; may be empty.
  std::function<void(double, double)> progress;
};

/// Physics settings of the twin's pellets (MuJoCo contact parameters).
struct PhysicsOptions {
  double timestep_s = 0.002;          // s (semi-implicit Euler; contacts need solref >= 2 steps)
  double sliding_friction = 0.6;      // ceramic on steel and on ceramic, roughly
  double torsional_friction = 0.002;  // m
  double rolling_friction = 0.0005;   // m: lying pellets stop rolling
  double contact_time_constant_s = 0.004;  // solref[0]: stiffer than MuJoCo's 0.02 s default
  // Contact dimension 6: sliding, torsional and rolling friction. Without rolling friction the
  // multi-point contacts of a lying cylinder keep it creeping at mm/s.
  int condim = 6;
  // MuJoCo's no-slip post-pass: soft contacts let a pellet perched on others creep until it
  // tips, long after the pile looked settled.
  int noslip_iterations = 3;
  int contacts_per_pellet = 8;  // sizes MuJoCo's preallocated contact buffer (about 5 used)
};

/// How close the simulation came to MuJoCo's preallocated limits, and whether it complained.
struct SimulationHealth {
  int warnings = 0;          // MuJoCo warnings so far (any is a defect: full buffers lose contacts)
  int max_contacts = 0;      // most contacts at once
  int contact_capacity = 0;  // nconmax
  int max_constraint_rows = 0;
  int constraint_rows_capacity = 0;  // njmax
};

/// The cell world. Not thread-safe.
class CellWorld {
 public:
  /// A world with pellets at the given poses (X_BasePellet, at rest). Throws binpick::Error
  /// when MuJoCo rejects the generated model.
  CellWorld(const hw::CellConfig& config, const std::vector<hw::Pose>& X_BasePellets,
            PhysicsOptions physics = {});
  ~CellWorld();
  CellWorld(CellWorld&&) noexcept;
  CellWorld& operator=(CellWorld&&) noexcept;

  /// Drops options.pellets pellets into the boat from seeded random poses (options.layers levels
  /// falling at once) and lets them settle. The same options give the same pile, to the bit, with
  /// the same build (std:: distributions differ between standard libraries).
  /// Throws binpick::Error for options out of range, and when MuJoCo ran out of contact or
  /// constraint buffers (the pile would be wrong).
  static CellWorld DropPile(const hw::CellConfig& config, const PileOptions& options,
                            PhysicsOptions physics = {});

  /// Advances the simulation.
  void Step(double seconds);
  /// Simulated time since the world was made, s.
  double Time() const;

  int PelletCount() const;
  hw::Pose PelletPose(int id) const;
  /// Speed of the fastest pellet's centre, m/s.
  double MaxPelletSpeed() const;
  /// The deepest interpenetration among current contacts, m (0 when none).
  double MaxPenetration() const;
  std::vector<PelletTruth> Truth() const;

  /// A picture of the boat seen straight from above (orthographic, pixel_m per pixel), shaded by
  /// height; pellets coloured by class (standing red, slanted green, lying blue), the boat grey.
  /// Written as an RGB PNG; throws binpick::Error when the file cannot be written.
  void WriteTopViewPng(const std::filesystem::path& file, double pixel_m = 0.0005) const;

  /// The MJCF of the world as it is now (pellets where they lie, at rest), for inspection and
  /// for writing next to the ground truth.
  std::string Mjcf() const;

  /// Simulated time DropPile took until every pellet was slower than the settle speed, s.
  double SettleTime() const;
  /// Whether DropPile's pile settled within max_settle_time_s.
  bool Settled() const;

  SimulationHealth Health() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The MJCF text of the cell with the pellets at the given poses.
std::string BuildCellMjcf(const hw::CellConfig& config, const std::vector<hw::Pose>& X_BasePellets,
                          const PhysicsOptions& physics);

}  // namespace binpick::twin

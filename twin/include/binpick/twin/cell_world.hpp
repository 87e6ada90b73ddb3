// The cell's physical world in MuJoCo: the KR 5 arc with its tool (suction cup on a rod, the
// scanner and the camera beside it), the boat on its table with the pellets in it, the guide
// tube over its collector, and the floor.
//
// The scene is generated from the cell configuration (boat, tube, tool and pellet dimensions,
// the calibrated tool frames) and the arm's MJCF (scenes/kr5_arc.xml), so that the twin and the
// configuration cannot disagree about dimensions. Positions are in the robot base frame, which
// is MuJoCo's world frame. MuJoCo's headers stay in twin/src.
//
// The arm is driven, as a position-controlled industrial arm is: MoveArm() sets its joints every
// step and nothing pushes it back; its contacts with the fixed cell are recorded as collisions.
//
// Sleeping: a pellet that has been at rest for a while is held still and touches only what moves
// (the awake pellets, the arm, the carried pellet) until something moving comes near it; then it
// wakes and the physics moves it again. A settled pile costs almost nothing to simulate, and a
// pellet at rest does not creep the way MuJoCo's soft contacts make it creep.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <binpick/hw/calibration_targets.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/hw/pellet_posture.hpp>
#include <binpick/hw/pose.hpp>

namespace binpick::twin {

/// How a pellet lies (hw::PostureOfAxis classifies it; perception reports the same).
using PelletClass = hw::PelletPosture;
using hw::ToString;

/// Where a pellet is.
enum class PelletLocation {
  kBoat,       // inside the boat's interior
  kHeld,       // on the suction cup
  kTube,       // inside the guide tube's bore, on its way down (or stuck)
  kCollector,  // in the collector below the tube: placed
  kMouth,      // on the tube's mouth or jammed in it, blocking it (neither placed nor lost yet)
  kLost,       // anywhere else: on the floor, the table, a boat wall
};

std::string_view ToString(PelletLocation location);

/// Ground truth of one pellet.
struct PelletTruth {
  int id = 0;
  hw::Pose X_BasePellet;  // centre of the cylinder; its z axis is the pellet axis
  PelletClass pellet_class = PelletClass::kLying;
  /// Of the pellet's surface as seen from straight above (its area projected on the horizontal
  /// plane), the fraction that no other pellet covers, in [0, 1].
  double visible_fraction = 0.0;
  bool inside_boat = true;  // the centre lies inside the boat interior
  PelletLocation location = PelletLocation::kBoat;
};

/// The suction cup's seal: when it forms and how much it holds.
///
/// The cup seals on a pellet when its tip touches a flat end or the curved side nearly
/// square-on: the cup axis within max_angle of the surface's inward normal, the tip within
/// max_gap of the surface (or pressed into it up to max_press), and the whole cup on the surface
/// (on an end face: the cup's centre at most radius - cup radius from the pellet axis; on the
/// side: at most half the length - cup radius from the middle along the axis; the cup's bellows
/// take the side's curvature). A sealed pellet is held by the vacuum on the cup's area: it comes
/// off when the pull away from the cup exceeds that force, when the shear exceeds friction times
/// what is left of it, or when the moment about the cup's rim exceeds the force times the cup's
/// radius over two.
struct SuctionOptions {
  double max_angle_rad = 10.0 * 3.14159265358979323846 / 180.0;  // rad
  double max_gap_m = 0.0008;                                     // m, above the surface
  double max_press_m = 0.003;                                    // m, into the surface
  double vacuum_pa = 60e3;                                       // Pa below ambient
  double friction = 0.5;                                         // cup on pellet
};

/// The robot touching the fixed cell (boat, table, tube, collector, floor), or a pellet with
/// anything but the cup.
struct Collision {
  double time_s = 0.0;       // simulated
  std::string robot_geom;    // the arm's or the tool's geom ("link_5", "tool_cup", ...)
  std::string other_geom;    // what it touched
  double penetration_m = 0;  // deepest at that moment
};

/// Whether the arm or tool touched the fixed cell (boat, table, tube, collector, floor): KUKA's
/// collision detection stops the arm then. Brushing a pellet is not one.
bool TouchesFixedCell(const Collision& c);
/// "collision at 12.345 s: tool_cup touched boat_wall_0 (0.12 mm deep)".
std::string Describe(const Collision& c);

/// What the suction did on its own (the seal formed or broke).
struct SuctionEvent {
  double time_s = 0.0;
  int pellet = -1;
  bool sealed = false;  // true: formed; false: broken or released
  std::string reason;   // "sealed on the end face", "pulled off: 3.2 N over 3.0 N", "released"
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
  // Ratio of frictional to normal constraint stiffness (elliptic cones). At MuJoCo's default of
  // 1 friction is soft: pellets resting on slopes of the pile creep for seconds (a 10-seed sweep
  // of 100-pellet piles: 0.8 to over 5 s to settle); at 10 they stop within about 1.4 s.
  double impratio = 10.0;
  int contacts_per_pellet = 8;  // sizes MuJoCo's preallocated contact buffer (about 5 used)
  // Sleeping (see the top of this file). Off: every pellet is simulated all the time.
  bool sleep = true;
  double sleep_speed_mps = 1e-3;   // m/s: a pellet slower than this ...
  double sleep_after_s = 0.3;      // s: ... for this long falls asleep
  double wake_distance_m = 0.002;  // m: something moving this close wakes it: the robot, or
  double wake_speed_mps = 0.01;    // m/s: a pellet faster than this (above the sleep speed, so
                                   // that the settling jitter of its neighbours does not)
  SuctionOptions suction;
};

/// How close the simulation came to MuJoCo's preallocated limits, and whether it complained.
struct SimulationHealth {
  int warnings = 0;          // MuJoCo warnings so far (any is a defect: full buffers lose contacts)
  int max_contacts = 0;      // most contacts at once
  int contact_capacity = 0;  // nconmax
  int max_constraint_rows = 0;
  int constraint_rows_capacity = 0;  // njmax
  long max_stack_use = 0;            // mjtNums of MuJoCo's scratch stack, most at once
  long stack_capacity = 0;           // nstack
};

/// The calibration targets the world shows (hw/calibration_targets.hpp): the camera and the laser
/// see them; nothing collides with them (they stand where the robot is sent to look, not to
/// touch).
using CalibrationTargets = hw::CalibrationTargets;

namespace internal {
struct WorldAccess;  // the twin's sensors read the MuJoCo model (twin/src/world_access.hpp)
}

/// The cell world. Not thread-safe.
class CellWorld {
 public:
  /// A world with pellets at the given poses (X_BasePellet, at rest). Throws binpick::Error
  /// when MuJoCo rejects the generated model.
  CellWorld(const hw::CellConfig& config, const std::vector<hw::Pose>& X_BasePellets,
            PhysicsOptions physics = {}, CalibrationTargets targets = {});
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

  /// Advances the simulation; the arm holds still.
  void Step(double seconds);

  /// The world is not thread-safe. When threads share it (the virtual KUKA controller steps it
  /// while the PC's camera renders it and the command line reads its truth), each holds this
  /// lock around every use; a world used on one thread needs none.
  std::mutex& Mutex() const;

  // ---- The arm (driven: see the top of this file) ----

  /// Moves the arm linearly in joint space from where it is to q over `seconds` (a whole number
  /// of time steps, at least one), advancing the simulation; the robot's interpolator calls this
  /// once per control cycle. Throws binpick::Error for a non-finite q.
  void MoveArm(const hw::Joints& q, double seconds);
  /// Puts the arm at q at once, at rest (the start of a test, not a motion).
  void SetArmJoints(const hw::Joints& q);
  hw::Joints ArmJoints() const;
  /// The flange and the TCP (the cup's tip) as MuJoCo's model has them.
  hw::Pose FlangePose() const;
  hw::Pose TcpPose() const;
  /// Collisions since the last call, oldest first; one entry per touching pair and contact
  /// episode (a pair that keeps touching is reported once, when it starts).
  std::vector<Collision> TakeCollisions();

  // ---- Suction ----

  /// Switches the vacuum on or off. On: the cup seals on the first pellet it touches square-on
  /// (SuctionOptions). Off: a held pellet is released and falls.
  void SetSuction(bool on);
  bool SuctionOn() const;
  /// The vacuum switch: true while the cup holds a seal.
  bool Vacuum() const;
  /// The pellet on the cup, or -1.
  int HeldPellet() const;
  /// Seals formed and broken since the last call, oldest first.
  std::vector<SuctionEvent> TakeSuctionEvents();
  /// Simulated time since the world was made, s.
  double Time() const;

  int PelletCount() const;
  hw::Pose PelletPose(int id) const;
  /// Speed of the fastest pellet's centre, m/s.
  double MaxPelletSpeed() const;
  /// The deepest interpenetration among current contacts, m (0 when none; sleeping pellets
  /// touch only what moves).
  double MaxPenetration() const;
  std::vector<PelletTruth> Truth() const;
  PelletLocation Location(int id) const;
  /// Sets a pellet moving (it wakes): a knock, for tests of what the cell notices. A pellet on the
  /// cup or in the collector is left alone. Throws binpick::Error for a bad id or velocity.
  void PushPellet(int id, const Eigen::Vector3d& velocity_mps);
  /// Puts a pellet at rest at a pose (it wakes): something left where it should not be, such as
  /// a pellet across the tube's mouth, for tests of what the cell notices. Not the pellet on the
  /// cup nor one in the collector; throws binpick::Error for a bad id or pose.
  void PlacePellet(int id, const hw::Pose& X_BasePellet);
  /// The pellet on the cup slips: it shifts across the cup's face by `shift_m` (TCP frame x and
  /// y; z is ignored) and the cup keeps its seal. Throws binpick::Error when none is held or the
  /// shift is not finite.
  void SlipHeldPellet(const Eigen::Vector2d& shift_m);
  /// Pellets asleep now (0 when PhysicsOptions::sleep is off).
  int AsleepCount() const;

  /// A picture of the boat seen straight from above (orthographic, pixel_m per pixel), shaded by
  /// height; pellets coloured by class (standing red, slanted green, lying blue), the boat grey.
  /// Written as an RGB PNG; throws binpick::Error when the file cannot be written.
  void WriteTopViewPng(const std::filesystem::path& file, double pixel_m = 0.0005) const;

  /// A rendered picture of the boat and what is around it (MuJoCo's renderer on OSMesa: no
  /// display or GPU needed), seen obliquely from above the tube's side; pellets in their own
  /// matte black. Written as an RGB PNG; throws binpick::Error when rendering or writing fails.
  void WriteOverviewPng(const std::filesystem::path& file, int width_px = 1280,
                        int height_px = 960) const;

  /// The MJCF of the world as it is now (pellets where they lie, at rest), for inspection and
  /// for writing next to the ground truth.
  std::string Mjcf() const;

  /// Simulated time DropPile took until every pellet was slower than the settle speed, s.
  double SettleTime() const;
  /// The deepest interpenetration when DropPile's pile had settled, before it fell asleep, m
  /// (asleep, pellets no longer touch each other, so MaxPenetration() does not see it).
  double SettlePenetration() const;
  /// Whether DropPile's pile settled within max_settle_time_s.
  bool Settled() const;

  SimulationHealth Health() const;

 private:
  friend struct internal::WorldAccess;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// What the robot's controller does with the world's new collisions each cycle: appends them all
/// to `log` (under `log_mutex`) and returns the first touch of the fixed cell, described, or "".
std::string TakeCollisions(CellWorld& world, std::vector<Collision>& log, std::mutex& log_mutex);

/// The MJCF text of the cell with the pellets at the given poses; the arm from arm_mjcf (which
/// must use degrees and the xyz Euler sequence, and have a body kr5_base and a site flange).
std::string BuildCellMjcf(const hw::CellConfig& config, const std::vector<hw::Pose>& X_BasePellets,
                          const PhysicsOptions& physics, const std::filesystem::path& arm_mjcf,
                          const CalibrationTargets& targets = {});

}  // namespace binpick::twin

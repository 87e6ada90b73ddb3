#include "twin_cell.hpp"

#include <chrono>
#include <cmath>
#include <mutex>
#include <random>
#include <thread>

#include <spdlog/spdlog.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/kuka_robot.hpp>
#include <binpick/krl/krl.hpp>
#include <binpick/twin/controller_arm.hpp>
#include <binpick/twin/virtual_controller.hpp>

namespace binpick::control::internal {

namespace {

twin::LaserOptions Laser(const hw::CellConfig& cfg, std::uint64_t seed) {
  twin::LaserOptions laser = twin::LaserOptions::ForModel(cfg.scanner.model);
  laser.seed = seed;
  return laser;
}

twin::CameraOptions CameraOptionsFor(std::uint64_t seed) {
  twin::CameraOptions options;
  options.seed = seed;
  return options;
}

// A KRL file parsed, or an Error that lists what the interpreter cannot take, file and line.
krl::Module Parse(const std::filesystem::path& file) {
  krl::ParseResult r = krl::ParseFile(file.string());
  if (!r.Ok()) {
    std::string text = "the KUKA twin's program " + file.string() + " does not parse:";
    for (const std::string& e : r.errors) text += "\n  " + e;
    throw Error(text);
  }
  return std::move(r.module);
}

// The twin's devices, owned, on a world that is owned or not.
struct TwinParts : Rig::Parts {
  std::unique_ptr<twin::CellWorld> own_world;
  std::unique_ptr<twin::SimulatedRobot> sim_robot;
  std::unique_ptr<twin::SimulatedCamera> sim_camera;
  std::unique_ptr<twin::SimulatedScanner> sim_scanner;
};

std::unique_ptr<Rig> TwinRig(std::unique_ptr<TwinParts> parts, const hw::CellConfig& cfg,
                             Needs needs, const TwinSensors& sensors) {
  TwinParts& p = *parts;
  p.sim_robot = std::make_unique<twin::SimulatedRobot>(cfg, *p.world);
  p.robot = p.sim_robot.get();
  if (needs.camera) {
    p.sim_camera =
        std::make_unique<twin::SimulatedCamera>(cfg, *p.world, CameraOptionsFor(sensors.seed));
    p.camera = p.sim_camera.get();
  }
  if (needs.scanner) {
    twin::LaserOptions laser = Laser(cfg, sensors.seed);
    laser.latency_s = sensors.scanner_latency_s;
    p.sim_scanner = std::make_unique<twin::SimulatedScanner>(cfg, *p.world, *p.sim_robot, laser);
    p.scanner = p.sim_scanner.get();
  }
  auto rig = std::make_unique<Rig>(std::move(parts));
  if (p.sim_camera) Rig::BringUp(p, *p.sim_camera);
  if (p.sim_scanner) Rig::BringUp(p, *p.sim_scanner);
  Rig::BringUp(p, *p.sim_robot);
  return rig;
}

}  // namespace

std::unique_ptr<Rig> MakeTwinRigOnTargets(const hw::CellConfig& truth,
                                          const hw::CalibrationTargets& targets, Needs needs,
                                          const TwinSensors& sensors) {
  auto parts = std::make_unique<TwinParts>();
  parts->own_world = std::make_unique<twin::CellWorld>(truth, std::vector<hw::Pose>{},
                                                       twin::PhysicsOptions{}, targets);
  parts->world = parts->own_world.get();
  return TwinRig(std::move(parts), truth, needs, sensors);
}

std::unique_ptr<Rig> MakeTwinRigOnWorld(const hw::CellConfig& cfg, twin::CellWorld& world,
                                        const TwinSensors& sensors) {
  auto parts = std::make_unique<TwinParts>();
  parts->world = &world;
  return TwinRig(std::move(parts), cfg, Needs{}, sensors);
}

std::filesystem::path TwinCellOptions::DefaultKrlProgram() { return BINPICK_KRL_PROGRAM; }

TwinCell::TwinCell(const hw::CellConfig& wc, twin::CellWorld w)
    : world_config(wc), world(std::move(w)) {}

TwinCell::~TwinCell() {
  // The controller's thread drives the world and calls the scanner: it goes first.
  if (controller_) controller_->Stop();
  for (hw::Device* d : std::initializer_list<hw::Device*>{camera_.get(), scanner_.get(),
                                                          simulated_.get(), kuka_.get()}) {
    if (d && d->IsActive()) d->Deactivate();
  }
}

hw::Robot& TwinCell::Robot() {
  if (kuka_) return *kuka_;
  return *simulated_;
}

twin::ArmCycles& TwinCell::Arm() {
  if (arm_) return *arm_;
  return *simulated_;
}

std::vector<twin::Collision> TwinCell::Collisions() const {
  return arm_ ? arm_->Collisions() : simulated_->Collisions();
}

void TwinCell::Finish(double seconds) {
  if (controller_) controller_->Stop();
  std::lock_guard lock(world.Mutex());
  world.Step(seconds);
}

std::string TwinCell::ControllerOutcome() const {
  return controller_ ? controller_->Outcome() : std::string();
}

void TwinCell::StartKukaTwin(const TwinCellOptions& o, krl::Module program,
                             std::vector<krl::Module> data) {
  // The driver as on the cell, on loopback and on a port of the system's choosing (two twins may
  // run at once), its clock the world's.
  hw::CellConfig pc = world_config;
  pc.robot.backend = hw::RobotBackend::kKuka;
  pc.robot.kuka.listen_address = "127.0.0.1";
  pc.robot.kuka.controller_address = "127.0.0.1";
  pc.robot.kuka.port = 0;
  // Its silence limit is the virtual controller's own wait for an answer (2 s): the controller
  // steps the physics and the scanner inside its cycle, which on a slow machine (a sanitizer
  // build) can take longer than the cell's ten cycles without the controller being gone.
  hw::KukaRobotConfig driver = hw::KukaRobotConfig::From(pc);
  driver.silence = std::chrono::milliseconds(2000);
  kuka_ = std::make_unique<hw::KukaRobot>("robot", driver, clock_);
  kuka_->Configure();
  kuka_->Activate();

  twin::VirtualControllerOptions vo;
  vo.pc_address = "127.0.0.1";
  vo.pc_port = kuka_->Port();
  vo.lock_step = !o.real_time;
  vo.rsi_config_dir = o.krl_program.parent_path().string();  // the controller's INIT folder
  arm_->Couple(vo);
  controller_ = std::make_unique<twin::VirtualController>(pc, std::move(vo));
  controller_->Start(std::move(program), std::move(data));
  // The program's start: BAS, the RSI objects, ST_ETHERNET's connect, the first exchanges.
  if (!kuka_->WaitConnected(std::chrono::seconds(10), 3)) {
    if (!controller_->Outcome().empty())
      throw Error("the KUKA twin's program ended before it connected: " + controller_->Outcome());
    throw Error("the KUKA twin's controller did not connect to 127.0.0.1:" +
                std::to_string(kuka_->Port()) + " within 10 s");
  }
  spdlog::info("KUKA twin: {} runs on the virtual controller, connected to port {}",
               o.krl_program.filename().string(), kuka_->Port());
}

std::unique_ptr<TwinCell> TwinCell::Make(const hw::CellConfig& config, const TwinCellOptions& o,
                                         std::ostream& err) {
  hw::CellConfig truth = o.truth ? *o.truth : config;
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
  // The KUKA twin's program first: a program that does not parse is said before the pile falls.
  krl::Module program;
  std::vector<krl::Module> data;
  if (o.robot == TwinRobot::kKukaTwin) {
    program = Parse(o.krl_program);
    std::filesystem::path dat = o.krl_program;
    dat.replace_extension(".dat");
    if (std::filesystem::exists(dat)) data.push_back(Parse(dat));
    // As the KRC's compiler: every name resolves before the program is selected.
    std::vector<krl::Module> all = data;
    all.insert(all.begin(), program);
    const std::vector<std::string> unresolved = krl::Resolve(all);
    if (!unresolved.empty()) {
      std::string text = "the KUKA twin's program " + o.krl_program.string() +
                         " does not load (binpick krl check lists the same):";
      for (const std::string& e : unresolved) text += "\n  " + e;
      throw Error(text);
    }
  }
  twin::CellWorld world = MakePile(truth, o.pile, err);
  std::unique_ptr<TwinCell> cell(new TwinCell(truth, std::move(world)));
  cell->tube_offset_m = offset;
  const std::uint64_t seed = o.pile.seed;
  if (o.robot == TwinRobot::kSimulated) {
    cell->simulated_ = std::make_unique<twin::SimulatedRobot>(cell->world_config, cell->world);
  } else {
    cell->clock_ = std::make_shared<twin::SimClock>();
    cell->arm_ =
        std::make_unique<twin::ControllerArm>(cell->world_config, cell->world, cell->clock_);
  }
  cell->scanner_ = std::make_unique<twin::SimulatedScanner>(
      cell->world_config, cell->world, cell->Arm(), Laser(cell->world_config, seed));
  cell->camera_ = std::make_unique<twin::SimulatedCamera>(cell->world_config, cell->world,
                                                          CameraOptionsFor(seed));
  for (hw::Device* d : std::initializer_list<hw::Device*>{
           cell->simulated_.get(), cell->scanner_.get(), cell->camera_.get()}) {
    if (!d) continue;
    d->Configure();
    d->Activate();
  }
  if (o.robot == TwinRobot::kKukaTwin) cell->StartKukaTwin(o, std::move(program), std::move(data));
  return cell;
}

}  // namespace binpick::control::internal

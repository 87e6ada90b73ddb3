// The cell's MJCF, generated from the cell configuration and the arm's model file.
#include <cmath>
#include <cstdio>
#include <sstream>

#include <tinyxml2.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/tool.hpp>
#include <binpick/twin/arm_model.hpp>
#include <binpick/twin/cell_world.hpp>

#include "arm_as_built.hpp"
#include "cell_layout.hpp"

namespace binpick::twin {

namespace {

using namespace internal;

// Numbers in the MJCF text with every bit kept: the same inputs give the same model.
std::string Num(double v) {
  char text[40];
  std::snprintf(text, sizeof text, "%.17g", v);
  return text;
}

std::string Vec(const Eigen::Vector3d& p) {
  return Num(p.x()) + " " + Num(p.y()) + " " + Num(p.z());
}

std::string Quat(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  return Num(q.w()) + " " + Num(q.x()) + " " + Num(q.y()) + " " + Num(q.z());
}

std::string PoseAttrs(const hw::Pose& X) {
  return "pos=\"" + Vec(X.translation()) + "\" quat=\"" + Quat(X.linear()) + "\"";
}

std::string Category(int contype, int conaffinity, int group) {
  return "contype=\"" + std::to_string(contype) + "\" conaffinity=\"" +
         std::to_string(conaffinity) + "\" group=\"" + std::to_string(group) + "\"";
}

const std::string& FixedCategory() {
  static const std::string c = Category(kFixedBit, kFixedAffinity, kFixedGroup);
  return c;
}

// A box geom; `extra` adds attributes (collision category, group).
std::string Box(const std::string& name, const Eigen::Vector3d& centre,
                const Eigen::Vector3d& half_size, const char* rgba, const std::string& extra) {
  return "      <geom name=\"" + name + "\" type=\"box\" pos=\"" + Vec(centre) + "\" size=\"" +
         Vec(half_size) + "\" rgba=\"" + rgba + "\" " + extra + "/>\n";
}

// An open box: floor and four walls of thickness t around an interior of L x W x H whose floor
// is at z = 0, growing outwards.
std::string OpenBox(const std::string& prefix, double L, double W, double H, double t,
                    const char* rgba, const std::string& extra) {
  return Box(prefix + "floor", {0, 0, -t / 2}, {L / 2 + t, W / 2 + t, t / 2}, rgba, extra) +
         Box(prefix + "wall_xp", {L / 2 + t / 2, 0, H / 2}, {t / 2, W / 2 + t, H / 2}, rgba,
             extra) +
         Box(prefix + "wall_xn", {-L / 2 - t / 2, 0, H / 2}, {t / 2, W / 2 + t, H / 2}, rgba,
             extra) +
         Box(prefix + "wall_yp", {0, W / 2 + t / 2, H / 2}, {L / 2, t / 2, H / 2}, rgba, extra) +
         Box(prefix + "wall_yn", {0, -W / 2 - t / 2, H / 2}, {L / 2, t / 2, H / 2}, rgba, extra);
}

std::string ElementText(const tinyxml2::XMLElement& e) {
  tinyxml2::XMLPrinter printer;
  e.Accept(&printer);
  return printer.CStr();
}

const tinyxml2::XMLElement* FindByName(const tinyxml2::XMLElement* root, const char* tag,
                                       const char* name) {
  for (const tinyxml2::XMLElement* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
    const char* n = e->Attribute("name");
    if (std::string_view(e->Name()) == tag && n && std::string_view(n) == name) return e;
    if (const tinyxml2::XMLElement* found = FindByName(e, tag, name)) return found;
  }
  return nullptr;
}

// The tool on the flange, in the flange frame (hw::ToolSolids, which the pick planner checks
// collisions with): the cup in its own body at the TCP (the one suction welds pellets to), the
// rest on the flange.
std::string ToolBodies(const hw::CellConfig& config) {
  const std::string robot = Category(kRobotBit, kRobotAffinity, kRobotGroup);
  std::ostringstream x;
  std::string cup;
  for (const hw::ToolSolid& s : hw::ToolSolids(config)) {
    const bool is_cup = s.name == kCupGeom;
    const hw::Pose X =
        is_cup ? config.calibration.X_FlangeTcp.inverse() * s.X_FlangeSolid : s.X_FlangeSolid;
    const char* rgba = s.name == "tool_cup"          ? "0.15 0.15 0.2 1"
                       : s.name == "scanner_housing" ? "0.8 0.1 0.1 1"
                       : s.name == "camera_housing"  ? "0.2 0.3 0.8 1"
                       : s.name == "tool_rod"        ? "0.7 0.7 0.72 1"
                                                     : "0.5 0.5 0.55 1";
    std::ostringstream g;
    g << "<geom name=\"" << s.name << "\" ";
    if (s.kind == hw::ToolSolid::Kind::kCylinder) {
      g << "type=\"cylinder\" size=\"" << Num(s.half_extents_m.x()) << " "
        << Num(s.half_extents_m.z()) << "\" ";
    } else {
      g << "type=\"box\" size=\"" << Vec(s.half_extents_m) << "\" ";
    }
    g << PoseAttrs(X) << " rgba=\"" << rgba << "\" " << robot << "/>\n";
    if (is_cup) {
      cup = g.str();
    } else {
      x << "            " << g.str();
    }
  }
  x << "            <body name=\"" << kTcpBody << "\" " << PoseAttrs(config.calibration.X_FlangeTcp)
    << ">\n              " << cup << "            </body>\n";
  return x.str();
}

// The arm from its MJCF file: its defaults as class "kr5", its body tree with the tool attached
// at the flange site. Returns {defaults, bodies}.
std::pair<std::string, std::string> ArmParts(const hw::CellConfig& config,
                                             const std::filesystem::path& arm_mjcf) {
  tinyxml2::XMLDocument doc;
  const std::string where = "twin: arm model '" + arm_mjcf.string() + "'";
  if (doc.LoadFile(arm_mjcf.c_str()) != tinyxml2::XML_SUCCESS) {
    throw Error(where + ": " + (doc.ErrorStr() ? doc.ErrorStr() : "cannot be read"));
  }
  tinyxml2::XMLElement* root = doc.FirstChildElement("mujoco");
  if (!root) throw Error(where + ": no <mujoco> root element");
  const tinyxml2::XMLElement* compiler = root->FirstChildElement("compiler");
  const char* angle = compiler ? compiler->Attribute("angle") : nullptr;
  const char* seq = compiler ? compiler->Attribute("eulerseq") : nullptr;
  if (!angle || std::string_view(angle) != "degree" || !seq || std::string_view(seq) != "xyz") {
    throw Error(where + ": the cell needs <compiler angle=\"degree\" eulerseq=\"xyz\">");
  }
  tinyxml2::XMLElement* defaults = root->FirstChildElement("default");
  tinyxml2::XMLElement* world = root->FirstChildElement("worldbody");
  tinyxml2::XMLElement* base =
      world ? const_cast<tinyxml2::XMLElement*>(FindByName(world, "body", "kr5_base")) : nullptr;
  if (!base) throw Error(where + ": no body named 'kr5_base'");
  // A real arm's errors, which the controller's kinematics do not know.
  if (config.robot.as_built) ApplyArmAsBuilt(*root, *config.robot.as_built, where);
  const tinyxml2::XMLElement* flange = FindByName(base, "site", "flange");
  if (!flange) throw Error(where + ": no site named 'flange'");

  // The arm is driven, not simulated (a position-controlled industrial arm does not yield to
  // pellets): CellWorld sets its joints every step, and a large armature makes it heavy enough
  // that neither gravity nor contacts move it within a step.
  std::string default_text;
  if (defaults) {
    tinyxml2::XMLElement* joint = defaults->FirstChildElement("joint");
    if (!joint) joint = defaults->InsertNewChildElement("joint");
    joint->SetAttribute("armature", "10000");
    tinyxml2::XMLElement* geom = defaults->FirstChildElement("geom");
    if (!geom) geom = defaults->InsertNewChildElement("geom");
    geom->SetAttribute("contype", kRobotBit);
    geom->SetAttribute("conaffinity", kRobotAffinity);
    geom->SetAttribute("group", kRobotGroup);
    for (const tinyxml2::XMLElement* e = defaults->FirstChildElement(); e;
         e = e->NextSiblingElement()) {
      default_text += "    " + ElementText(*e);
    }
  }
  base->SetAttribute("childclass", "kr5");

  // The tool's frame: a body where the flange site is.
  tinyxml2::XMLElement* link6 = const_cast<tinyxml2::XMLElement*>(flange->Parent()->ToElement());
  tinyxml2::XMLElement* mount = link6->InsertNewChildElement("body");
  mount->SetAttribute("name", "flange");
  for (const char* a : {"pos", "quat", "euler", "axisangle", "xyaxes", "zaxis"}) {
    if (const char* v = flange->Attribute(a)) mount->SetAttribute(a, v);
  }
  mount->InsertNewText("@TOOL@");
  std::string bodies = ElementText(*base);
  const std::size_t at = bodies.find("@TOOL@");
  bodies.replace(at, 6, "\n" + ToolBodies(config));
  return {default_text, bodies};
}

// The calibration targets: fixed bodies, seen (fixed group) but touching nothing.
std::string TargetBodies(const hw::CellConfig& config, const CalibrationTargets& targets) {
  const std::string seen = Category(0, 0, kFixedGroup) + " material=\"matte_ceramic\"";
  const std::string printed = Category(0, 0, kFixedGroup) + " material=\"board_print\"";
  std::ostringstream x;
  int k = 0;
  for (const CalibrationTargets::Board& b : targets.boards) {
    const double s = b.square_m;
    // The plate: the squares and a white margin of a square and a half round them (the
    // detector needs the quiet border), 3 mm thick, its face at the board's z = 0.
    const double margin = 1.5 * s;
    const Eigen::Vector3d lo(-s - margin, -s - margin, 0.000005);
    const Eigen::Vector3d hi(b.inner_cols * s + margin, b.inner_rows * s + margin, 0.003);
    x << "    <body name=\"target_board_" << k << "\" " << PoseAttrs(b.X_BaseBoard) << ">\n";
    x << Box("target_board_" + std::to_string(k) + "_plate", (lo + hi) / 2, (hi - lo) / 2,
             "0.6 0.6 0.6 1", printed);
    // Black squares printed on it, 10 um thick (seen at 40 deg, thicker squares' sides would
    // widen them by a visible fraction of a pixel), their middle at the board's z = 0, the
    // plate's face 5 um behind it (the depth buffer resolves 1 um there).
    for (int a = -1; a < b.inner_cols; ++a) {
      for (int c = -1; c < b.inner_rows; ++c) {
        if (((a + c) & 1) != 0) continue;
        x << Box("target_board_" + std::to_string(k) + "_sq_" + std::to_string(a + 1) + "_" +
                     std::to_string(c + 1),
                 {(a + 0.5) * s, (c + 0.5) * s, 0.0}, {s / 2, s / 2, 0.000005}, "0.03 0.03 0.03 1",
                 seen);
      }
    }
    x << "    </body>\n";
    ++k;
  }
  k = 0;
  const double floor_z = (config.boat.X_BaseBoat * Eigen::Vector3d::Zero()).z();
  for (const CalibrationTargets::Sphere& sp : targets.spheres) {
    const std::string name = "target_sphere_" + std::to_string(k++);
    x << "    <body name=\"" << name << "\" pos=\"" << Vec(sp.centre_Base) << "\">\n"
      << "      <geom name=\"" << name << "\" type=\"sphere\" size=\"" << Num(sp.radius_m)
      << "\" rgba=\"0.8 0.8 0.8 1\" " << seen << "/>\n";
    const double post_top = -0.8 * sp.radius_m;
    const double post_bottom = floor_z - sp.centre_Base.z();
    if (post_top > post_bottom) {
      x << "      <geom name=\"" << name << "_post\" type=\"cylinder\" pos=\"0 0 "
        << Num((post_top + post_bottom) / 2) << "\" size=\"0.003 "
        << Num((post_top - post_bottom) / 2) << "\" rgba=\"0.3 0.3 0.3 1\" " << seen << "/>\n";
    }
    x << "    </body>\n";
  }
  k = 0;
  for (const CalibrationTargets::Block& bl : targets.blocks) {
    const std::string name = "target_block_" + std::to_string(k++);
    x << "    <body name=\"" << name << "\" " << PoseAttrs(bl.X_BaseBlock) << ">\n"
      << Box(name, Eigen::Vector3d::Zero(), bl.size_m / 2, "0.8 0.8 0.8 1", seen)
      << "    </body>\n";
  }
  return x.str();
}

}  // namespace

std::string BuildCellMjcf(const hw::CellConfig& config, const std::vector<hw::Pose>& X_BasePellets,
                          const PhysicsOptions& physics, const std::filesystem::path& arm_mjcf,
                          const CalibrationTargets& targets) {
  return internal::BuildCellMjcf(config, X_BasePellets, physics, arm_mjcf,
                                 internal::SolverSizesFor(X_BasePellets.size(), physics), targets);
}

internal::SolverSizes internal::SolverSizesFor(std::size_t pellets, const PhysicsOptions& physics) {
  SolverSizes s;
  s.contacts = 200 + static_cast<std::size_t>(physics.contacts_per_pellet) * pellets;
  s.rows = static_cast<std::size_t>(physics.condim) * s.contacts;
  // The solver was measured to use 4 x rows x dofs (a free joint per pellet, six arm joints).
  s.stack = 5 * s.rows * 6 * (pellets + 1) + 1'000'000;
  return s;
}

std::string internal::BuildCellMjcf(const hw::CellConfig& config,
                                    const std::vector<hw::Pose>& X_BasePellets,
                                    const PhysicsOptions& physics,
                                    const std::filesystem::path& arm_mjcf, const SolverSizes& sizes,
                                    const CalibrationTargets& targets) {
  const hw::BoatConfig& boat = config.boat;
  const hw::PelletConfig& pellet = config.pellet;
  const hw::TubeConfig& tube = config.tube;
  const auto [arm_defaults, arm_bodies] = ArmParts(config, arm_mjcf);
  const std::size_t n = X_BasePellets.size();

  std::ostringstream x;
  x << "<mujoco model=\"binpick_cell\">\n"
    << "  <!-- Generated by binpick::twin::BuildCellMjcf from the cell configuration and "
    << arm_mjcf.filename().string() << "; edit those, not this. -->\n"
    << "  <compiler angle=\"degree\" eulerseq=\"xyz\" autolimits=\"true\"/>\n"
    // multiccd: several contact points between convex shapes, so that a pellet can stand on
    // another one (MuJoCo's single-point convex contact topples it).
    << "  <option timestep=\"" << Num(physics.timestep_s)
    << "\" integrator=\"Euler\" cone=\"elliptic\" impratio=\"" << Num(physics.impratio)
    << "\" noslip_iterations=\"" << physics.noslip_iterations << "\">\n"
    << "    <flag multiccd=\"enable\"/>\n"
    << "  </option>\n"
    << "  <size nconmax=\"" << sizes.contacts << "\" njmax=\"" << sizes.rows << "\" nstack=\""
    << sizes.stack
    << "\"/>\n"
    // Pictures: the offscreen buffer is sized by the renderer; soft light, visible shadows. No
    // multisampling: on OSMesa it doubled the camera's frame time (88 to 160 ms at 1280 x 1024).
    // With calibration targets 4 samples: a real lens blurs the board's edges, which the twin's
    // unfiltered rendering would alias into steps (0.3 px rms on the corners, against 0.1 px).
    << "  <visual>\n"
    << "    <headlight ambient=\"0.25 0.25 0.25\" diffuse=\"0.3 0.3 0.3\"/>\n"
    << "    <quality shadowsize=\"2048\" offsamples=\"" << (targets.boards.empty() ? 0 : 4)
    << "\"/>\n"
    << "  </visual>\n"
    // Surfaces as the camera sees them (the geoms' own colours stay: they are what the laser's
    // reflectance follows): ceramic pellets matte, the boat bare sheet metal with a sheen.
    << "  <asset>\n"
    << "    <material name=\"matte_ceramic\" specular=\"0.03\" shininess=\"0.05\"/>\n"
    << "    <material name=\"sheet_metal\" specular=\"0.6\" shininess=\"0.35\"/>\n"
    // A calibration board lit evenly (as a diffusely lit or backlit board is): under the cell's
    // two lamps its shading biased the corners' refinement, the principal point by 1 to 1.5 px.
    << "    <material name=\"board_print\" specular=\"0\" shininess=\"0\" emission=\"1\"/>\n"
    << "  </asset>\n"
    << "  <default>\n"
    << "    <geom solref=\"" << Num(physics.contact_time_constant_s) << " 1\" friction=\""
    << Num(physics.sliding_friction) << " " << Num(physics.torsional_friction) << " "
    << Num(physics.rolling_friction) << "\"/>\n"
    << "    <default class=\"kr5\">\n"
    << arm_defaults << "    </default>\n"
    << "    <default class=\"pellet\">\n"
    << "      <geom type=\"cylinder\" size=\"" << Num(pellet.diameter_m / 2) << " "
    << Num(pellet.length_m / 2) << "\" density=\"" << Num(pellet.density_kg_m3) << "\" condim=\""
    << physics.condim << "\" " << Category(kAwakeBit, kAwakeAffinity, kPelletGroup)
    << " rgba=\"0.04 0.04 0.04 1\" material=\"matte_ceramic\"/>\n"
    << "    </default>\n"
    << "  </default>\n"
    << "  <worldbody>\n"
      // The cell's lamps: two above the boat's far side, at either end, aimed at its centre, so
      // that the arm over the boat does not throw its shadow across it; the pellets do throw
      // theirs.
      ;
  for (const double end : {-1.0, 1.0}) {
    const Eigen::Vector3d at = boat.X_BaseBoat.translation();
    const Eigen::Vector3d lamp = boat.X_BaseBoat * Eigen::Vector3d(0.45 * end, 0.6, 1.1);
    x << "    <light name=\"lamp_" << (end < 0 ? "xn" : "xp") << "\" pos=\"" << Vec(lamp)
      << "\" dir=\"" << Vec((at - lamp).normalized())
      << "\" directional=\"false\" diffuse=\"0.3 0.3 0.3\" specular=\"0.2 0.2 0.2\"/>\n";
  }

  // The hall floor, below everything else: what falls beside the boat or the tube ends here.
  const hw::Pose& X_BaseTube = tube.X_BaseTube;
  const double tube_bottom_z = (X_BaseTube * Eigen::Vector3d(0, 0, -tube.length_m)).z();
  const double floor_z = std::min(0.0, tube_bottom_z - kCollectorGap - kCollectorDepth - 0.01);
  x << "    <geom name=\"floor\" type=\"plane\" size=\"3 3 0.1\" pos=\"0 0 " << Num(floor_z)
    << "\" rgba=\"0.3 0.3 0.3 1\" " << FixedCategory() << "/>\n";

  // The boat: floor and four walls of sheet metal, its frame at the centre of the interior floor.
  const double t = boat.wall_thickness_m;
  const double L = boat.interior_length_m;
  const double W = boat.interior_width_m;
  const double H = boat.wall_height_m;
  x << "    <body name=\"boat\" " << PoseAttrs(boat.X_BaseBoat) << ">\n";
  // What is seen (cameras, scanners, pictures) has the configured sheet thickness. What collides
  // is at least 20 mm thick, growing outwards so the interior keeps its size: a pellet pressed
  // 1.5 mm into a 3 mm box would be pushed out through its far side.
  x << OpenBox(
      "boat_", L, W, H, t, "0.62 0.64 0.66 1",
      Category(kBoatSheetBit, kBoatSheetAffinity, kFixedGroup) + " material=\"sheet_metal\"");
  x << OpenBox("boat_collision_", L, W, H, std::max(t, 0.020), "0 0 0 0",
               Category(kBoatProxyBit, kBoatProxyAffinity, kCollisionOnlyGroup));
  x << Box("table", {0, 0, -t - 0.02}, {L / 2 + 0.15, W / 2 + 0.15, 0.02}, "0.35 0.3 0.25 1",
           FixedCategory());
  x << "    </body>\n";

  // The guide tube: its frame at the centre of the mouth, z up the tube; a ring of staves (MuJoCo
  // has no hollow cylinder) whose flat inner faces touch the configured bore. Below it the
  // collector, an open box.
  constexpr int kStaves = 16;
  constexpr double kTubeWall = 0.003;
  const double bore = tube.inner_diameter_m / 2;
  const double half_width = (bore + kTubeWall) * std::tan(hw::kPi / kStaves);
  x << "    <body name=\"tube\" " << PoseAttrs(X_BaseTube) << ">\n";
  for (int k = 0; k < kStaves; ++k) {
    const double phi = 2 * hw::kPi * k / kStaves;
    const Eigen::Vector3d centre((bore + kTubeWall / 2) * std::cos(phi),
                                 (bore + kTubeWall / 2) * std::sin(phi), -tube.length_m / 2);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    x << "      <geom name=\"tube_stave_" << k << "\" type=\"box\" pos=\"" << Vec(centre)
      << "\" quat=\"" << Quat(R) << "\" size=\"" << Num(kTubeWall / 2) << " " << Num(half_width)
      << " " << Num(tube.length_m / 2) << "\" rgba=\"0.75 0.75 0.78 1\" "
      << FixedCategory()
      // A polished bore: its own low friction wins over the pellet's (priority), so that a
      // pellet with 0.5 mm clearance slides down instead of wedging.
      << " priority=\"1\" friction=\"0.1 0.001 0.0001\"/>\n";
  }
  x << "      <body name=\"collector\" pos=\"0 0 "
    << Num(-tube.length_m - kCollectorGap - kCollectorDepth) << "\">\n";
  // Lined with a damping pad, thick enough that a pellet does not pass through its soft contact:
  // falling the tube's length a pellet arrives at about 1.7 m/s, and on stiff contacts it would
  // bounce out. The pad's contact (priority) is soft and damped.
  x << OpenBox("collector_", kCollectorWidth, kCollectorWidth, kCollectorDepth, 0.003,
               "0.3 0.5 0.3 1", FixedCategory());
  x << Box("collector_pad", {0, 0, kCollectorPad / 2},
           {kCollectorWidth / 2, kCollectorWidth / 2, kCollectorPad / 2}, "0.2 0.3 0.2 1",
           FixedCategory() + " priority=\"1\" solref=\"0.02 1.5\" friction=\"1 0.01 0.001\"");
  // A lid with a square opening just round the tube: only what goes down the tube gets in; a
  // pellet that misses the mouth ends on the lid or the floor (lost).
  {
    const double hole = 2 * (bore + kTubeWall) + 0.002;
    const double lid = 0.003;
    const double W2 = kCollectorWidth / 2;
    const double side = (kCollectorWidth - hole) / 2;
    const double z = kCollectorDepth + lid / 2;
    x << Box("collector_lid_xp", {hole / 2 + side / 2, 0, z}, {side / 2, W2, lid / 2},
             "0.3 0.5 0.3 1", FixedCategory());
    x << Box("collector_lid_xn", {-hole / 2 - side / 2, 0, z}, {side / 2, W2, lid / 2},
             "0.3 0.5 0.3 1", FixedCategory());
    x << Box("collector_lid_yp", {0, hole / 2 + side / 2, z}, {hole / 2, side / 2, lid / 2},
             "0.3 0.5 0.3 1", FixedCategory());
    x << Box("collector_lid_yn", {0, -hole / 2 - side / 2, z}, {hole / 2, side / 2, lid / 2},
             "0.3 0.5 0.3 1", FixedCategory());
  }
  x << "      </body>\n";
  x << "    </body>\n";

  x << "    " << arm_bodies << "\n";
  x << TargetBodies(config, targets);

  for (std::size_t i = 0; i < n; ++i) {
    const std::string name = PelletName(static_cast<int>(i));
    x << "    <body name=\"" << name << "\" " << PoseAttrs(X_BasePellets[i]) << ">\n"
      << "      <freejoint name=\"" << name << "\"/>\n"
      << "      <geom name=\"" << name << "\" class=\"pellet\"/>\n"
      << "    </body>\n";
  }
  x << "  </worldbody>\n";
  // Suction: one weld per pellet between the cup and the pellet, switched on when the cup seals
  // on it (CellWorld sets the relative pose at that moment).
  if (n > 0) {
    x << "  <equality>\n";
    for (std::size_t i = 0; i < n; ++i) {
      const int id = static_cast<int>(i);
      x << "    <weld name=\"" << SuctionWeldName(id) << "\" body1=\"" << kTcpBody << "\" body2=\""
        << PelletName(id) << "\" active=\"false\" solref=\"" << Num(physics.contact_time_constant_s)
        << " 1\"/>\n";
    }
    x << "  </equality>\n";
  }
  x << "</mujoco>\n";
  return x.str();
}

}  // namespace binpick::twin

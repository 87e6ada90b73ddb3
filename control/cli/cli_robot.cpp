// binpick robot fk / ik: the KR 5 arc's kinematics in KUKA's conventions.
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <ostream>

#include <binpick/control/cli.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/kr5.hpp>
#include <binpick/hw/numbers.hpp>

#include "commands.hpp"

namespace binpick::control::internal {

namespace {

struct RobotOptions {
  std::string config;
  bool flange = false;
  std::vector<double> values;  // A1..A6 or X Y Z A B C
  std::vector<double> near;    // A1..A6, deg
};

// The tool and envelope the command works with: the configuration's, or none with --flange.
struct Tooling {
  hw::Pose X_FlangeTcp = hw::Pose::Identity();
  std::optional<hw::SafetyEnvelope> envelope;
  hw::Joints home = hw::JointsFromDegrees({0, -90, 90, 0, 90, 0});
  std::string tcp_name = "flange";
};

Tooling LoadTooling(const RobotOptions& o) {
  Tooling t;
  if (o.flange) return t;
  const hw::CellConfig cfg = hw::LoadCellConfig(o.config);
  t.X_FlangeTcp = cfg.calibration.X_FlangeTcp;
  t.envelope = cfg.safety;
  t.home = cfg.robot.home;
  t.tcp_name = "TCP";
  return t;
}

std::string FormatJoints(const hw::Joints& q) {
  std::string text;
  for (int i = 0; i < hw::kNumJoints; ++i) {
    char part[32];
    std::snprintf(part, sizeof part, "%s%8.2f", i ? " " : "",
                  hw::RoundForPrinting(hw::RadToDeg(q[i]), 2));
    text += part;
  }
  return text;
}

// Plausible magnitudes: an axis or an orientation angle within two turns, a position within 10 m
// of the base (the KR 5 arc reaches 1.4 m). Past them the command line refuses the number (a
// usage error) rather than wrapping an angle round or reporting a pose unreachable.
constexpr double kMostDeg = 720.0;
constexpr double kMostMm = 10000.0;

// X Y Z A B C: the first three in mm, the last three in deg.
void CheckPose(const std::vector<double>& v) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    const bool angle = i >= 3;
    const double most = angle ? kMostDeg : kMostMm;
    if (!(std::abs(v[i]) <= most))
      throw CLI::ValidationError("XYZABC", std::string(1, "XYZABC"[i]) + " = " +
                                               FormatNumber(v[i]) + (angle ? " deg" : " mm") +
                                               " is outside -" + FormatNumber(most) + " to " +
                                               FormatNumber(most) + (angle ? " deg" : " mm"));
  }
}

void AddCommonOptions(CLI::App* cmd, RobotOptions& o) {
  o.config = hw::DefaultConfigPath().string();
  cmd->add_option("--config", o.config, "cell configuration: X_FlangeTcp, home, safety envelope")
      ->capture_default_str();
  cmd->add_flag("--flange", o.flange,
                "poses are of the flange, without tool or safety envelope (no configuration)");
}

int Forward(CliContext& ctx, const RobotOptions& o) {
  const Tooling tooling = LoadTooling(o);
  const hw::Kr5Kinematics kinematics(tooling.X_FlangeTcp);
  hw::Joints q;
  for (int i = 0; i < hw::kNumJoints; ++i)
    q[i] = hw::DegToRad(o.values[static_cast<std::size_t>(i)]);
  ctx.out << "axes A1..A6 (deg): " << FormatJoints(q) << "\n";
  ctx.out << "flange (mm, deg):  " << hw::FormatKuka(hw::ToKuka(kinematics.ForwardFlange(q)))
          << "\n";
  const hw::Pose X_BaseTcp = kinematics.Forward(q);
  if (!o.flange) {
    ctx.out << "TCP (mm, deg):     " << hw::FormatKuka(hw::ToKuka(X_BaseTcp)) << "\n";
  }
  int code = kExitOk;
  if (const int j = kinematics.Limits().FirstViolation(q); j >= 0) {
    char text[160];
    std::snprintf(text, sizeof text,
                  "outside the joint limits: A%d = %.2f deg, allowed [%.0f, %.0f]\n", j + 1,
                  hw::RadToDeg(q[j]), hw::RadToDeg(kinematics.Limits().min[j]),
                  hw::RadToDeg(kinematics.Limits().max[j]));
    ctx.out << text;
    code = kExitUnreachable;
  }
  if (tooling.envelope) {
    const std::string violation = tooling.envelope->Violation(X_BaseTcp.translation());
    if (!violation.empty()) {
      ctx.out << "outside the safety envelope: " << violation << "\n";
      code = kExitUnreachable;
    }
  }
  return code;
}

int Inverse(CliContext& ctx, const RobotOptions& o) {
  const Tooling tooling = LoadTooling(o);
  const hw::Kr5Kinematics kinematics(tooling.X_FlangeTcp);
  const auto& v = o.values;
  const hw::Pose X_BaseTcp = hw::FromKuka({v[0], v[1], v[2], v[3], v[4], v[5]});
  hw::Joints near = tooling.home;
  if (!o.near.empty()) {
    for (int i = 0; i < hw::kNumJoints; ++i) {
      near[i] = hw::DegToRad(o.near[static_cast<std::size_t>(i)]);
    }
  }
  ctx.out << "target " << tooling.tcp_name
          << " (mm, deg): " << hw::FormatKuka(hw::ToKuka(X_BaseTcp)) << "\n";
  // Every reason the robot would refuse the pose, not just the first.
  const hw::IkResult ik = kinematics.Inverse(X_BaseTcp, near);
  std::vector<std::string> reasons;
  if (!ik.Reachable()) reasons.push_back(ik.reason);
  if (tooling.envelope) {
    const std::string violation = tooling.envelope->Violation(X_BaseTcp.translation());
    if (!violation.empty()) reasons.push_back("outside the safety envelope: " + violation);
  }
  if (!reasons.empty()) {
    for (const std::string& reason : reasons) ctx.out << "unreachable: " << reason << "\n";
    return kExitUnreachable;
  }
  ctx.out << ik.solutions.size() << " solution" << (ik.solutions.size() == 1 ? "" : "s")
          << " within joint limits (A1..A6, deg):\n";
  for (std::size_t i = 0; i < ik.solutions.size(); ++i) {
    char head[64];
    std::snprintf(head, sizeof head, "  %2zu  %-26s", i + 1, ik.solutions[i].branch.Name().c_str());
    ctx.out << head << FormatJoints(ik.solutions[i].q) << "\n";
  }
  const hw::IkSolution& chosen = ik.solutions[*ik.nearest];
  ctx.out << "chosen: #" << (*ik.nearest + 1) << " " << chosen.branch.Name()
          << ", the quickest to reach from A1..A6 (deg)" << FormatJoints(near) << "\n";
  ctx.out << "chosen A1..A6 (deg): " << FormatJoints(chosen.q) << "\n";
  return kExitOk;
}

}  // namespace

void AddRobotCommands(CLI::App& app, CliContext& ctx) {
  CLI::App* robot = app.add_subcommand("robot", "KR 5 arc kinematics (KUKA conventions)");
  robot->require_subcommand(1);

  auto fk_options = std::make_shared<RobotOptions>();
  CLI::App* fk = robot->add_subcommand(
      "fk",
      "Forward kinematics: axes A1..A6 (deg) to the flange and TCP pose X Y Z A B C (mm, deg)");
  fk->add_option("A1..A6", fk_options->values, "axis values in degrees")
      ->expected(6)
      ->required()
      ->check(RealIn(-kMostDeg, kMostDeg, "deg"));
  AddCommonOptions(fk, *fk_options);
  fk->callback(Guarded(ctx, [&ctx, fk_options] { return Forward(ctx, *fk_options); }));

  auto ik_options = std::make_shared<RobotOptions>();
  CLI::App* ik = robot->add_subcommand(
      "ik",
      "Inverse kinematics: a TCP pose X Y Z A B C (mm, deg) to every solution within the joint "
      "limits, and the one chosen");
  ik->add_option("XYZABC", ik_options->values, "pose in mm and degrees")->expected(6)->required();
  ik->add_option("--near", ik_options->near,
                 "choose the solution quickest to reach from these axes A1..A6 (deg); default: "
                 "the configured home")
      ->expected(6)
      ->check(RealIn(-kMostDeg, kMostDeg, "deg"));
  AddCommonOptions(ik, *ik_options);
  ik->callback(
      [ik_options, run = Guarded(ctx, [&ctx, ik_options] { return Inverse(ctx, *ik_options); })] {
        CheckPose(ik_options->values);  // a usage error, before anything runs
        run();
      });
}

}  // namespace binpick::control::internal

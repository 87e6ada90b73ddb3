#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <binpick/twin/motion.hpp>
#include <binpick/twin/virtual_controller.hpp>

#include "rsi_graph.hpp"

namespace binpick::twin {

namespace {

krl::Value Struct(const std::string& type,
                  std::initializer_list<std::pair<const char*, double>> f) {
  krl::Value v;
  v.type = krl::Value::Type::kStruct;
  v.text = type;
  for (const auto& [n, x] : f) v.fields.emplace_back(n, x);
  return v;
}

}  // namespace

// A motion the advance run planned: what it needs to be planned again from where the arm is (a
// blend), and the motion planned from the end of the one before.
struct PlannedMotion {
  std::string kind;
  krl::Value target;
  std::string frame;
  std::string approximation;
  AxisLimits axes;
  CartesianLimits cartesian;
  double apo_cdis_mm = 0, apo_cptp_percent = 0, apo_cvel_percent = 0, apo_cori_deg = 0;
  Motion motion = Motion::Ptp(hw::Joints::Zero(), hw::Joints::Zero(), AxisLimits{});
};

struct VirtualController::Impl {
  hw::CellConfig cfg;
  VirtualControllerOptions o;
  hw::Kr5Kinematics kinematics;
  hw::Joints q;
  std::optional<Motion> motion;
  PlannedMotion running;  // the running motion's parameters (its approximation zone)
  bool braking = false;
  std::map<int, PlannedMotion> plans;  // planned, not started
  int next_plan = 1;
  std::optional<hw::Joints> planned_end;  // where the last planned motion ends
  std::map<int, double> sen;
  std::map<int, int> sen_int;
  std::map<int, bool> in, out;
  std::array<double, 13> vel_axis{100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100};
  std::array<double, 13> acc_axis{100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100};
  double vel_cp = 0.25;  // m/s
  double acc_cp = 2.0;   // m/s^2
  double ov_pro = 100;   // %
  double apo_cdis = 0, apo_cptp = 0, apo_cvel = 0, apo_cori = 0;
  RsiGraph rsi{o, RsiIo{in, out, sen, sen_int}};
  mutable std::mutex mutex;  // q and outcome, read from other threads
  std::string outcome;

  Impl(const hw::CellConfig& c, VirtualControllerOptions opt)
      : cfg(c),
        o(std::move(opt)),
        kinematics(c.calibration.X_FlangeTcp),
        q(o.start_joints ? *o.start_joints : c.robot.home) {}

  AxisLimits Axes() const {
    return ScaledAxisLimits(kinematics.Limits(), std::clamp(vel_axis[1] * ov_pro / 1e4, 0.01, 1.0),
                            std::clamp(acc_axis[1] / 100.0, 0.01, 1.0));
  }

  // PTP, LIN, PTP_REL or LIN_REL planned from `q0` with the parameters of `p`.
  Motion Plan(const PlannedMotion& p, const hw::Joints& q0) const {
    const std::string& kind = p.kind;
    const krl::Value& target = p.target;
    const auto ptp = [&](const hw::Joints& goal) {
      Result<Motion> checked = Motion::CheckedPtp(kinematics, q0, goal, p.axes, cfg.safety);
      if (!checked)
        throw krl::KrlError(kind + " to " + hw::FormatKuka(hw::ToKuka(kinematics.Forward(goal))) +
                            ": " + checked.Error());
      return *checked;
    };
    if (target.Field("A1") || target.Field("A2") || target.Field("A3") || target.Field("A4") ||
        target.Field("A5") || target.Field("A6")) {  // an axis position
      if (!kind.starts_with("PTP"))
        throw krl::KrlError(kind + " to an axis position: only PTP and PTP_REL take one");
      const bool relative = kind == "PTP_REL";
      hw::Joints goal = q0;
      for (int i = 0; i < hw::kNumJoints; ++i)
        if (const double* a = target.Field("A" + std::to_string(i + 1)))
          goal[i] = (relative ? q0[i] : 0.0) + hw::DegToRad(*a);
      return ptp(goal);
    }
    const hw::KukaPose now = hw::ToKuka(kinematics.Forward(q0));
    const auto field = [&](const char* n, double fallback) {
      const double* f = target.Field(n);
      return f ? *f : fallback;
    };
    hw::Pose goal;
    if (kind.ends_with("_REL")) {
      const hw::Pose delta = hw::FromKuka({field("X", 0), field("Y", 0), field("Z", 0),
                                           field("A", 0), field("B", 0), field("C", 0)});
      const hw::Pose current = kinematics.Forward(q0);
      if (p.frame == "#TOOL") {
        goal = current * delta;
      } else {  // the base: a translation, and the rotation about the TCP
        goal = current;
        goal.translation() += delta.translation();
        goal.linear() = delta.linear() * current.linear();
      }
    } else {
      goal = hw::FromKuka({field("X", now.x_mm), field("Y", now.y_mm), field("Z", now.z_mm),
                           field("A", now.a_deg), field("B", now.b_deg), field("C", now.c_deg)});
    }
    if (kind.starts_with("PTP")) {
      const std::string violation = cfg.safety.Violation(goal.translation());
      if (!violation.empty())
        throw krl::KrlError(kind + " to " + hw::FormatKuka(hw::ToKuka(goal)) +
                            ": outside the safety envelope: " + violation);
      // Status and Turn choose the configuration; without them the KRC keeps the arm's Status
      // and takes the nearest Turn.
      const hw::StatusTurn current = hw::StatusTurnOf(kinematics, q0);
      const double* s = kind == "PTP" ? target.Field("S") : nullptr;
      const double* t = kind == "PTP" ? target.Field("T") : nullptr;
      const hw::IkResult ik = kinematics.Inverse(goal, q0);
      std::optional<hw::Joints> best;
      double best_d = 0;
      // An axis within 0.01 mrad of zero (or A5 so, for Status bit 2) matches either bit: the
      // PC's pose comes rounded to 0.1 um, and the sign of a zero angle is noise.
      constexpr double kZero_rad = 1e-5;
      const auto same = [&](int got, int want, int bit, double angle) {
        return std::abs(angle) < kZero_rad || ((got >> bit) & 1) == ((want >> bit) & 1);
      };
      for (const hw::IkSolution& sol : ik.solutions) {
        const hw::StatusTurn st = hw::StatusTurnOf(kinematics, sol.q);
        const int want_s = s ? static_cast<int>(std::lround(*s)) : current.status;
        if ((st.status & 3) != (want_s & 3) || !same(st.status, want_s, 2, sol.q[4])) continue;
        bool turn_ok = true;
        for (int i = 0; t && i < hw::kNumJoints; ++i)
          turn_ok = turn_ok && same(st.turn, static_cast<int>(std::lround(*t)), i, sol.q[i]);
        if (!turn_ok) continue;
        const double d = (sol.q - q0).cwiseAbs().sum();
        if (!best || d < best_d) {
          best = sol.q;
          best_d = d;
        }
      }
      if (!best) {
        char st[96];
        std::snprintf(st, sizeof st, "Status %d%s",
                      s ? static_cast<int>(std::lround(*s)) : current.status,
                      t ? (" Turn " + std::to_string(std::lround(*t))).c_str() : " (the arm's)");
        throw krl::KrlError(kind + " to " + hw::FormatKuka(hw::ToKuka(goal)) +
                            ": no configuration with " + st +
                            (ik.Reachable() ? " within the joint limits" : ": " + ik.reason));
      }
      return ptp(*best);
    }
    Result<Motion> lin = Motion::Lin(kinematics, q0, goal, p.cartesian, p.axes, cfg.safety);
    if (!lin)
      throw krl::KrlError(kind + " to " + hw::FormatKuka(hw::ToKuka(goal)) + ": " + lin.Error());
    return *lin;
  }
};

VirtualController::VirtualController(const hw::CellConfig& config, VirtualControllerOptions o)
    : impl_(std::make_unique<Impl>(config, std::move(o))) {}

VirtualController::~VirtualController() { Stop(); }

void VirtualController::Start(krl::Module program, std::vector<krl::Module> data) {
  if (thread_.joinable()) throw krl::KrlError("the virtual controller already runs a program");
  stop_ = false;
  {
    std::lock_guard lock(impl_->mutex);
    impl_->outcome.clear();
    stopped_.clear();
  }
  thread_ = std::thread([this, program = std::move(program), data = std::move(data)]() mutable {
    std::string end;
    try {
      krl::Interpreter run(std::move(program), std::move(data), *this);
      run.Run();
      end = run.Outcome();
    } catch (const std::exception& e) {
      end = e.what();
    }
    {
      std::lock_guard lock(impl_->mutex);
      impl_->outcome = end;
    }
    // The program has ended: RSI's connection goes with it (the PC's driver sees it at once, and
    // finds the outcome already set).
    impl_->rsi.Close();
  });
}

std::string VirtualController::Stopped() const {
  std::lock_guard lock(impl_->mutex);
  return stopped_;
}

void VirtualController::Stop() {
  {
    std::lock_guard lock(impl_->mutex);
    if (stopped_.empty()) stopped_ = "stopped";
  }
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  impl_->rsi.Close();
}

std::string VirtualController::Outcome() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->outcome;
}

hw::Joints VirtualController::Joints() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->q;
}

bool VirtualController::Cycle() {
  Impl& m = *impl_;
  if (stop_) return false;
  if (m.motion) {
    const hw::Joints next = m.motion->Advance(m.o.cycle_s, m.braking);
    {
      std::lock_guard lock(m.mutex);
      m.q = next;
    }
    if (m.motion->Done() || m.motion->Halted()) m.motion.reset();
  }
  time_s_ += m.o.cycle_s;
  // Real time: one cycle per 12 ms of wall time. Lock-step: as fast as the answers come while the
  // arm moves or a command runs; while the arm stands and the PC commands nothing (it thinks),
  // at the wall clock's pace, so that the PC's thinking takes the simulated time it takes.
  const bool paced =
      !m.o.lock_step || (!m.motion && m.rsi.PcCommand() == 0 && m.rsi.On() && m.o.pace_idle);
  if (paced) {
    const auto now = std::chrono::steady_clock::now();
    if (next_tick_.time_since_epoch().count() == 0 || next_tick_ < now - std::chrono::seconds(1))
      next_tick_ = now;
    next_tick_ += std::chrono::microseconds(static_cast<long>(m.o.cycle_s * 1e6));
    std::this_thread::sleep_until(next_tick_);
  } else {
    next_tick_ = {};
  }
  const bool suction = m.out[m.o.vacuum_out];
  if (m.o.on_cycle) {
    ArmFeedback feedback = m.o.on_cycle(m.q, suction);
    m.in[m.o.vacuum_in] = feedback.vacuum;
    if (!feedback.stop.empty()) {
      m.motion.reset();  // the arm stops where it is
      m.plans.clear();
      std::lock_guard lock(m.mutex);
      stopped_ = feedback.stop;
      return false;
    }
  } else {
    m.in[m.o.vacuum_in] = suction;
  }
  if (m.rsi.Running()) {
    if (const int cut = cut_link_.exchange(0); cut > 0) m.rsi.CutLink(cut);
    std::string why;
    const int before = m.rsi.LateInRow();
    const bool ok = m.rsi.Exchange(m.kinematics, m.q, &why,
                                   paced ? next_tick_ : std::chrono::steady_clock::time_point{});
    if (m.rsi.LateInRow() > before) ++late_total_;
    if (!ok) {
      std::lock_guard lock(m.mutex);
      stopped_ = why;
      return false;
    }
  }
  return true;
}

int VirtualController::PlanMotion(const std::string& kind, const krl::Value& target,
                                  const std::string& frame, const std::string& approximation) {
  Impl& m = *impl_;
  PlannedMotion p;
  p.kind = kind;
  p.target = target;
  p.frame = frame;
  p.approximation = approximation;
  p.axes = m.Axes();
  p.cartesian.speed_mps = m.vel_cp * m.ov_pro / 100.0;
  p.cartesian.acceleration_mps2 = m.acc_cp;
  p.apo_cdis_mm = m.apo_cdis;
  p.apo_cptp_percent = m.apo_cptp;
  p.apo_cvel_percent = m.apo_cvel;
  p.apo_cori_deg = m.apo_cori;
  if (approximation == "C_PTP" && m.apo_cptp <= 0)
    throw krl::KrlError(kind + " C_PTP with $APO.CPTP 0: set $APO (BAS(#INITMOV) does)");
  if (approximation == "C_DIS" && m.apo_cdis <= 0)
    throw krl::KrlError(kind + " C_DIS with $APO.CDIS 0: set $APO (BAS(#INITMOV) does)");
  const bool queued = m.motion || !m.plans.empty();
  const hw::Joints from = queued && m.planned_end ? *m.planned_end : m.q;
  p.motion = m.Plan(p, from);
  m.planned_end = p.motion.End();
  const int id = m.next_plan++;
  m.plans.emplace(id, std::move(p));
  return id;
}

void VirtualController::StartMotion(int id) {
  Impl& m = *impl_;
  const auto it = m.plans.find(id);
  if (it == m.plans.end()) throw krl::KrlError("a motion that was not planned (or discarded)");
  PlannedMotion p = std::move(it->second);
  m.plans.erase(it);
  // A blend, or a start from where a brake left the arm: planned again from here.
  if (m.motion || (p.motion.Start() - m.q).cwiseAbs().maxCoeff() > 1e-9) {
    p.motion = m.Plan(p, m.q);
    if (m.plans.empty()) m.planned_end = p.motion.End();
  }
  m.braking = false;
  m.motion = p.motion;
  m.running = std::move(p);
}

bool VirtualController::MotionDone() const { return !impl_->motion; }

bool VirtualController::InApproximationZone() const {
  const Impl& m = *impl_;
  if (!m.motion || m.braking || m.running.approximation.empty()) return false;
  const PlannedMotion& p = m.running;
  const double u = m.motion->U();
  if (p.approximation == "C_PTP") return 1.0 - u <= 0.5 * p.apo_cptp_percent / 100.0;
  if (p.approximation == "C_VEL") return u > 0.5 && 1.0 - u <= 0.5 * p.apo_cvel_percent / 100.0;
  const hw::Pose now = m.kinematics.Forward(m.q);
  const hw::Pose end = m.kinematics.Forward(m.motion->End());
  if (p.approximation == "C_ORI") {
    const double angle = Eigen::AngleAxisd(now.linear().transpose() * end.linear()).angle();
    return hw::RadToDeg(angle) <= p.apo_cori_deg;
  }
  return (end.translation() - now.translation()).norm() * 1e3 <= p.apo_cdis_mm;  // C_DIS
}

void VirtualController::Brake() {
  impl_->braking = true;
  impl_->plans.clear();
}

namespace {

krl::Value FrameValue(const hw::KukaPose& k) {
  return Struct("FRAME", {{"X", k.x_mm},
                          {"Y", k.y_mm},
                          {"Z", k.z_mm},
                          {"A", k.a_deg},
                          {"B", k.b_deg},
                          {"C", k.c_deg}});
}

}  // namespace

krl::Value VirtualController::Read(const std::string& name, int index) {
  Impl& m = *impl_;
  const auto in_range = [&](int n) {
    if (index < 1 || index > n)
      throw krl::KrlError(name + "[" + std::to_string(index) + "]: the index is 1 to " +
                          std::to_string(n));
  };
  if (name == "$SEN_PREA") return in_range(20), krl::Value::Real(m.sen[index]);
  if (name == "$SEN_PINT") return in_range(20), krl::Value::Int(m.sen_int[index]);
  if (name == "$IN") return in_range(4096), krl::Value::Bool(m.in[index]);
  if (name == "$OUT") return in_range(4096), krl::Value::Bool(m.out[index]);
  if (name == "$ANIN") return in_range(32), krl::Value::Real(0);
  if (name == "$VEL_AXIS")
    return in_range(12), krl::Value::Int(std::lround(m.vel_axis[static_cast<std::size_t>(index)]));
  if (name == "$ACC_AXIS")
    return in_range(12), krl::Value::Int(std::lround(m.acc_axis[static_cast<std::size_t>(index)]));
  if (name == "$VEL.CP") return krl::Value::Real(m.vel_cp);
  if (name == "$ACC.CP") return krl::Value::Real(m.acc_cp);
  if (name == "$APO.CDIS") return krl::Value::Real(m.apo_cdis);
  if (name == "$APO.CPTP") return krl::Value::Real(m.apo_cptp);
  if (name == "$APO.CVEL") return krl::Value::Real(m.apo_cvel);
  if (name == "$APO.CORI") return krl::Value::Real(m.apo_cori);
  if (name == "$OV_PRO") return krl::Value::Int(std::lround(m.ov_pro));
  if (name == "$TIMER") return in_range(32), krl::Value::Int(std::lround(time_s_ * 1e3));
  if (name == "$STOPMESS") return krl::Value::Bool(false);
  if (name == "$NULLFRAME") return FrameValue({});
  if (name == "TOOL_DATA" || name == "$TOOL") {
    // TOOL_DATA[1] is the cup's tip, taught at commissioning as calibration.X_FlangeTcp.
    if (name == "TOOL_DATA") in_range(16);
    return FrameValue(hw::ToKuka(m.cfg.calibration.X_FlangeTcp));
  }
  if (name == "BASE_DATA" || name == "$BASE") {
    if (name == "BASE_DATA") in_range(32);
    return FrameValue({});
  }
  if (name == "EERXMAXLATEPACKAGES") return krl::Value::Int(kMaxLatePackages);
  if (name == "EERXMAXLATEINPERCENT") return krl::Value::Int(kMaxLateInPercent);
  if (name == "EERXMAXFIELDOFVIEW") return krl::Value::Int(kMaxFieldOfView);
  if (name == "EERXFASTCYCLE") return krl::Value::Int(kFastCycle);
  if (name == "EERXERRORFLAG") return krl::Value::Int(kErrorFlag);
  if (name == "EERXPRECISION") return krl::Value::Int(kPrecision);
  if (name == "RSIUNIT_NO") return krl::Value::Int(0);
  if (name == "$POS_ACT") {
    const hw::KukaPose k = hw::ToKuka(m.kinematics.Forward(m.q));
    const hw::StatusTurn st = hw::StatusTurnOf(m.kinematics, m.q);
    return Struct("E6POS", {{"X", k.x_mm},
                            {"Y", k.y_mm},
                            {"Z", k.z_mm},
                            {"A", k.a_deg},
                            {"B", k.b_deg},
                            {"C", k.c_deg},
                            {"S", st.status},
                            {"T", st.turn}});
  }
  if (name == "$AXIS_ACT") {
    return Struct("E6AXIS", {{"A1", hw::RadToDeg(m.q[0])},
                             {"A2", hw::RadToDeg(m.q[1])},
                             {"A3", hw::RadToDeg(m.q[2])},
                             {"A4", hw::RadToDeg(m.q[3])},
                             {"A5", hw::RadToDeg(m.q[4])},
                             {"A6", hw::RadToDeg(m.q[5])}});
  }
  throw krl::KrlError("the virtual controller has no system variable " + name +
                      (index ? "[" + std::to_string(index) + "]" : ""));
}

void VirtualController::Write(const std::string& name, int index, const krl::Value& v) {
  Impl& m = *impl_;
  const auto in_range = [&](int n) {
    if (index < 1 || index > n)
      throw krl::KrlError(name + "[" + std::to_string(index) + "]: the index is 1 to " +
                          std::to_string(n));
  };
  const auto percent = [&](double x) {
    if (!(x >= 0 && x <= 100))
      throw krl::KrlError(name + " is a percentage, 0 to 100, not " + std::to_string(x));
    return x;
  };
  if (name == "$SEN_PREA") {
    in_range(20);
    m.sen[index] = v.Number();
  } else if (name == "$SEN_PINT") {
    in_range(20);
    m.sen_int[index] = static_cast<int>(std::lround(v.Number()));
  } else if (name == "$OUT") {
    in_range(4096);
    m.out[index] = v.Truth();
  } else if (name == "$VEL_AXIS") {
    in_range(12);
    m.vel_axis[static_cast<std::size_t>(index)] = percent(v.Number());
  } else if (name == "$ACC_AXIS") {
    in_range(12);
    m.acc_axis[static_cast<std::size_t>(index)] = percent(v.Number());
  } else if (name == "$VEL.CP") {
    if (!(v.Number() > 0 && v.Number() <= 2.0))
      throw krl::KrlError("$VEL.CP is 0 to 2 m/s (the KR 5's $VEL_MA.CP), not " +
                          std::to_string(v.Number()));
    m.vel_cp = v.Number();
  } else if (name == "$ACC.CP") {
    m.acc_cp = v.Number();
  } else if (name == "$APO.CDIS") {
    m.apo_cdis = v.Number();
  } else if (name == "$APO.CPTP") {
    m.apo_cptp = percent(v.Number());
  } else if (name == "$APO.CVEL") {
    m.apo_cvel = percent(v.Number());
  } else if (name == "$APO.CORI") {
    m.apo_cori = v.Number();
  } else if (name == "$OV_PRO") {
    m.ov_pro = percent(v.Number());
  } else if (name == "$TOOL" || name == "$BASE") {
    // The twin's arm carries the cup as calibrated: selecting another tool or base would move it
    // elsewhere than the PC planned, so only TOOL_DATA[1] / BASE_DATA[1] (or $NULLFRAME) match.
    const hw::KukaPose want =
        name == "$TOOL" ? hw::ToKuka(m.cfg.calibration.X_FlangeTcp) : hw::KukaPose{};
    const auto get = [&](const char* f) {
      const double* d = v.Field(f);
      return d ? *d : 0.0;
    };
    const double e = std::abs(get("X") - want.x_mm) + std::abs(get("Y") - want.y_mm) +
                     std::abs(get("Z") - want.z_mm) + std::abs(get("A") - want.a_deg) +
                     std::abs(get("B") - want.b_deg) + std::abs(get("C") - want.c_deg);
    if (e > 1e-3)
      throw krl::KrlError(
          name + " = " +
          hw::FormatKuka({get("X"), get("Y"), get("Z"), get("A"), get("B"), get("C")}) +
          ": the twin's cell has only " +
          (name == "$TOOL" ? "TOOL_DATA[1], the cup" : "BASE_DATA[1], the robot base"));
  } else if (name == "TOOL_DATA" || name == "BASE_DATA") {
    throw krl::KrlError(name + " is taught at commissioning (krl/README.md), not by the program");
  } else {
    throw krl::KrlError("the virtual controller cannot write the system variable " + name +
                        (index ? "[" + std::to_string(index) + "]" : ""));
  }
}

bool VirtualController::Call(const std::string& name, std::vector<krl::Value>& args,
                             krl::Value* result) {
  Impl& m = *impl_;
  if (name == "BAS") {
    if (args.empty() || args[0].type != krl::Value::Type::kEnum)
      throw krl::KrlError("BAS needs a command (#INITMOV ...)");
    const std::string& c = args[0].text;
    if (c == "#INITMOV") {
      // KUKA's BAS(#INITMOV, 0): the default speeds, accelerations and approximation distances.
      m.vel_axis.fill(100);
      m.acc_axis.fill(100);
      m.vel_cp = 2.0;
      m.acc_cp = 2.3;
      m.apo_cdis = 10;
      m.apo_cptp = 50;
      m.apo_cvel = 100;
      m.apo_cori = 10;
      return true;
    }
    if (c == "#VEL_PTP" || c == "#ACC_PTP") {
      const double v = args.size() > 1 ? args[1].Number() : 100;
      (c == "#VEL_PTP" ? m.vel_axis : m.acc_axis).fill(std::clamp(v, 0.0, 100.0));
      return true;
    }
    throw krl::KrlError("BAS(" + c +
                        ") is not modelled by the virtual controller (#INITMOV, "
                        "#VEL_PTP, #ACC_PTP are)");
  }
  return m.rsi.Call(name, args, result);
}

}  // namespace binpick::twin

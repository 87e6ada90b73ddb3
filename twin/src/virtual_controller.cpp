#include <chrono>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <binpick/hw/rsi.hpp>
#include <binpick/twin/motion.hpp>
#include <binpick/twin/virtual_controller.hpp>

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

struct VirtualController::Impl {
  hw::CellConfig cfg;
  VirtualControllerOptions o;
  hw::Kr5Kinematics kinematics;
  hw::Joints q;
  std::optional<Motion> motion;
  bool braking = false;
  std::map<int, double> sen;
  std::map<int, bool> in, out;
  std::array<double, 7> vel_axis{100, 100, 100, 100, 100, 100, 100};  // %, 1-based
  std::array<double, 7> acc_axis{100, 100, 100, 100, 100, 100, 100};
  double vel_cp = 0.25;  // m/s
  double acc_cp = 2.0;   // m/s^2
  double ov_pro = 100;   // %
  int fd = -1;
  bool rsi_on = false;
  std::map<int, int> mapped;  // $SEN_PREA index <- Ethernet object output index
  hw::rsi::Framer framer{"</Sen>"};
  std::uint64_t ipoc = 1000;
  int late_in_row = 0;
  int pc_command = 0;  // the command in the PC's last <Sen>
  int handles = 0;
  mutable std::mutex mutex;  // q and outcome, read from other threads
  std::string outcome;

  Impl(const hw::CellConfig& c, VirtualControllerOptions opt)
      : cfg(c),
        o(std::move(opt)),
        kinematics(c.calibration.X_FlangeTcp),
        q(o.start_joints ? *o.start_joints : c.robot.home) {}

  ~Impl() { Close(); }

  AxisLimits Axes() const {
    return ScaledAxisLimits(kinematics.Limits(), std::clamp(vel_axis[1] * ov_pro / 1e4, 0.01, 1.0),
                            std::clamp(acc_axis[1] / 100.0, 0.01, 1.0));
  }

  void Close() {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }

  bool Connect() {
    Close();  // a second ST_ETHERNET starts over
    sockaddr_in local{};
    local.sin_family = AF_INET;
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(o.pc_port));
    if (::inet_pton(AF_INET, o.local_address.c_str(), &local.sin_addr) != 1 ||
        ::inet_pton(AF_INET, o.pc_address.c_str(), &addr.sin_addr) != 1) {
      return false;
    }
    fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) return false;
    if (::bind(fd, reinterpret_cast<sockaddr*>(&local), sizeof local) != 0 ||
        ::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      Close();
      return false;
    }
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    // RSI's first frame after connecting is empty.
    const char empty[] = "<Rob Type=\"KUKA\"></Rob>\r\n";
    ::send(fd, empty, sizeof empty - 1, MSG_NOSIGNAL);
    return true;
  }

  // One exchange: our <Rob>, the PC's <Sen>. False when the link is gone or past the late limit
  // (`why` says which).
  bool Exchange(std::string* why) {
    hw::rsi::RobFrame rob;
    const hw::KukaPose k = hw::ToKuka(kinematics.Forward(q));
    rob.pose = {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg};
    for (int i = 0; i < hw::kNumJoints; ++i)
      rob.axes_deg[static_cast<std::size_t>(i)] = hw::RadToDeg(q[i]);
    rob.status = static_cast<int>(sen[8]);
    rob.vacuum = in[o.vacuum_in];
    rob.late = late_in_row;
    rob.ipoc = ++ipoc;
    char text[1024];
    const std::size_t n = hw::rsi::FormatRob(rob, text);
    if (::send(fd, text, n, MSG_NOSIGNAL) != static_cast<ssize_t>(n)) {
      *why = "the PC closed the RSI connection";
      return false;
    }
    const auto sent = std::chrono::steady_clock::now();
    const auto deadline =
        sent + (o.lock_step
                    ? std::chrono::milliseconds(2000)
                    : std::chrono::microseconds(static_cast<long>(o.cycle_s * 1e6 * 11 / 12)));
    bool answered = false;
    while (!answered) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(std::max<long>(0, left.count()))) <= 0) break;
      char chunk[2048];
      const ssize_t got = ::recv(fd, chunk, sizeof chunk, 0);
      if (got <= 0) {
        *why = "the PC closed the RSI connection";
        return false;
      }
      framer.Append({chunk, static_cast<std::size_t>(got)});
      while (auto doc = framer.Next()) {
        hw::rsi::SenFrame sen_frame;
        if (hw::rsi::ParseSen(*doc, &sen_frame) != hw::rsi::ParseStatus::kOk) continue;
        if (sen_frame.ipoc != rob.ipoc) continue;  // an old answer: late
        const std::array<double, 11> by_output = {0,
                                                  sen_frame.pose[0],
                                                  sen_frame.pose[1],
                                                  sen_frame.pose[2],
                                                  sen_frame.pose[3],
                                                  sen_frame.pose[4],
                                                  sen_frame.pose[5],
                                                  static_cast<double>(sen_frame.command),
                                                  0,
                                                  sen_frame.parameter,
                                                  sen_frame.speed};
        for (const auto& [index, output] : mapped)
          if (output >= 1 && output <= 10) sen[index] = by_output[static_cast<std::size_t>(output)];
        pc_command = sen_frame.command;
        answered = true;
      }
    }
    if (answered) {
      late_in_row = 0;
      return true;
    }
    ++late_in_row;
    if (late_in_row > o.max_late) {
      *why = "ERX: Defined timeout limit was reached (" + std::to_string(late_in_row) +
             " late answers)";
      return false;
    }
    return true;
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
    impl_->Close();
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
  impl_->Close();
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
      !m.o.lock_step || (!m.motion && m.pc_command == 0 && m.rsi_on && m.o.pace_idle);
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
      std::lock_guard lock(m.mutex);
      stopped_ = feedback.stop;
      return false;
    }
  } else {
    m.in[m.o.vacuum_in] = suction;
  }
  if (m.rsi_on && m.fd >= 0) {
    std::string why;
    const int before = m.late_in_row;
    const bool ok = m.Exchange(&why);
    if (m.late_in_row > before) ++late_total_;
    if (!ok) {
      std::lock_guard lock(m.mutex);
      stopped_ = why;
      return false;
    }
  }
  return true;
}

void VirtualController::StartMotion(const std::string& kind, const krl::Value& target,
                                    const std::string& frame) {
  Impl& m = *impl_;
  if (m.motion)  // the interpreter waits for each motion; only a RESUME without BRAKE leaves one
    throw krl::KrlError(kind +
                        ": the motion before it still runs (an interrupt that RESUMEs "
                        "while the arm moves needs a BRAKE first)");
  m.braking = false;
  const hw::Joints q0 = m.q;
  std::string why;
  const auto ptp = [&](const hw::Joints& goal) {
    std::optional<Motion> checked =
        Motion::CheckedPtp(m.kinematics, q0, goal, m.Axes(), m.cfg.safety, &why);
    if (!checked)
      throw krl::KrlError(kind + " to " + hw::FormatKuka(hw::ToKuka(m.kinematics.Forward(goal))) +
                          ": " + why);
    m.motion = std::move(checked);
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
    ptp(goal);
    return;
  }
  const hw::KukaPose now = hw::ToKuka(m.kinematics.Forward(q0));
  const auto field = [&](const char* n, double fallback) {
    const double* f = target.Field(n);
    return f ? *f : fallback;
  };
  hw::Pose goal;
  if (kind.ends_with("_REL")) {
    const hw::Pose delta = hw::FromKuka(
        {field("X", 0), field("Y", 0), field("Z", 0), field("A", 0), field("B", 0), field("C", 0)});
    const hw::Pose current = m.kinematics.Forward(q0);
    if (frame == "#TOOL") {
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
    // The target inside the envelope, solved nearest the axes now (what the PC checked too).
    const std::optional<hw::Joints> q = hw::PlanTarget(m.cfg.safety, m.kinematics, goal, q0, &why);
    if (!q) throw krl::KrlError(kind + " to " + hw::FormatKuka(hw::ToKuka(goal)) + ": " + why);
    ptp(*q);
    return;
  }
  CartesianLimits cart;
  cart.speed_mps = m.vel_cp * m.ov_pro / 100.0;
  cart.acceleration_mps2 = m.acc_cp;
  std::optional<Motion> lin =
      Motion::Lin(m.kinematics, q0, goal, cart, m.Axes(), m.cfg.safety, &why);
  if (!lin) throw krl::KrlError(kind + " to " + hw::FormatKuka(hw::ToKuka(goal)) + ": " + why);
  m.motion = std::move(lin);
}

bool VirtualController::MotionDone() const { return !impl_->motion; }

void VirtualController::Brake() { impl_->braking = true; }

krl::Value VirtualController::Read(const std::string& name, int index) {
  Impl& m = *impl_;
  if (name == "$SEN_PREA") return krl::Value::Real(m.sen[index]);
  if (name == "$IN") return krl::Value::Bool(m.in[index]);
  if (name == "$OUT") return krl::Value::Bool(m.out[index]);
  if (name == "$VEL_AXIS" && index >= 1 && index <= 6)
    return krl::Value::Real(m.vel_axis[static_cast<std::size_t>(index)]);
  if (name == "$ACC_AXIS" && index >= 1 && index <= 6)
    return krl::Value::Real(m.acc_axis[static_cast<std::size_t>(index)]);
  if (name == "$VEL.CP") return krl::Value::Real(m.vel_cp);
  if (name == "$ACC.CP") return krl::Value::Real(m.acc_cp);
  if (name == "$OV_PRO") return krl::Value::Real(m.ov_pro);
  if (name == "$TIMER") return krl::Value::Real(time_s_ * 1e3);
  if (name == "$POS_ACT") {
    const hw::KukaPose k = hw::ToKuka(m.kinematics.Forward(m.q));
    return Struct("E6POS", {{"X", k.x_mm},
                            {"Y", k.y_mm},
                            {"Z", k.z_mm},
                            {"A", k.a_deg},
                            {"B", k.b_deg},
                            {"C", k.c_deg}});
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
  if (name == "$SEN_PREA")
    m.sen[index] = v.Number();
  else if (name == "$OUT")
    m.out[index] = v.Truth();
  else if (name == "$VEL_AXIS" && index >= 1 && index <= 6)
    m.vel_axis[static_cast<std::size_t>(index)] = v.Number();
  else if (name == "$ACC_AXIS" && index >= 1 && index <= 6)
    m.acc_axis[static_cast<std::size_t>(index)] = v.Number();
  else if (name == "$VEL.CP")
    m.vel_cp = v.Number();
  else if (name == "$ACC.CP")
    m.acc_cp = v.Number();
  else if (name == "$OV_PRO")
    m.ov_pro = v.Number();
  else
    throw krl::KrlError("the virtual controller cannot write the system variable " + name +
                        (index ? "[" + std::to_string(index) + "]" : ""));
}

bool VirtualController::Call(const std::string& name, std::vector<krl::Value>& args,
                             krl::Value* result) {
  Impl& m = *impl_;
  *result = krl::Value::Int(0);  // RSIOK
  if (name == "BAS") return true;
  if (name == "ST_ETHERNET") {
    if (!m.Connect()) *result = krl::Value::Int(1);
    if (!args.empty()) args[0] = krl::Value::Int(++m.handles);
    return true;
  }
  if (name == "ST_MAP2SEN_PREA") {
    // (handle :OUT, container, object, output index, $SEN_PREA index)
    if (args.size() < 5) throw krl::KrlError("ST_MAP2SEN_PREA takes 5 arguments");
    m.mapped[static_cast<int>(args[4].Number())] = static_cast<int>(args[3].Number());
    args[0] = krl::Value::Int(++m.handles);
    return true;
  }
  if (name == "ST_ON" || name == "ST_ON1") {
    m.rsi_on = true;
    return true;
  }
  if (name == "ST_OFF") {
    m.rsi_on = false;
    return true;
  }
  if (name == "ST_SETPARAM" || name == "ST_SKIPSENS") return true;
  return false;
}

}  // namespace binpick::twin

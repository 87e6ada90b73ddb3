#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/kuka_robot.hpp>

namespace binpick::hw {

namespace {

std::array<double, 6> KukaArray(const Pose& X) {
  const KukaPose k = ToKuka(X);
  return {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg};
}

Pose FromArray(const std::array<double, 6>& p) {
  return FromKuka({p[0], p[1], p[2], p[3], p[4], p[5]});
}

bool IsFault(int status) { return status < 0; }

// A command runs for the scope's length: Stop() then counts (and an older one is forgotten).
class Running {
 public:
  Running(std::atomic<bool>& running, std::atomic<bool>& stop) : running_(running) {
    stop = false;
    running_ = true;
  }
  ~Running() { running_ = false; }
  Running(const Running&) = delete;
  Running& operator=(const Running&) = delete;

 private:
  std::atomic<bool>& running_;
};

}  // namespace

struct KukaRobot::Target {  // what the PC writes: $SEN_PREA[1..7, 9..12]
  std::array<double, 6> pose{};
  int status_bits = 0, turn_bits = 0;
  int command = 0;
  double parameter = 0.0;
  double speed = 0.0;
};

struct KukaRobot::Impl {
  Impl(KukaRobotConfig c, std::shared_ptr<const Clock> clock)
      : config_(std::move(c)),
        kinematics_(config_.X_FlangeTcp),
        clock_(std::move(clock)),
        silence_(config_.silence.count() > 0 ? config_.silence : 10 * config_.link.cycle),
        history_(
            static_cast<std::size_t>(std::max<long>(16, config_.pose_history / config_.link.cycle)),
            std::chrono::duration_cast<Timestamp>(silence_)),
        latencies_ns_(16384, 0) {}

  KukaRobotConfig config_;
  Kr5Kinematics kinematics_;
  std::shared_ptr<const Clock> clock_;
  std::chrono::milliseconds silence_;

  int server_ = -1;
  std::atomic<int> port_{0};
  std::atomic<bool> running_{false};
  std::atomic<bool> connected_{false};
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> executing_{false};  // an Execute() or AcknowledgeFault() runs
  std::thread cycle_;
  std::thread housekeeping_;

  // PC -> cycle thread: the target, taken with try_lock (the cycle keeps its last copy if busy).
  std::mutex target_mutex_;
  KukaRobot::Target target_;
  // Cycle thread -> everyone: the state and the pose history (try_lock by the cycle: a cycle
  // that finds it busy publishes next time).
  mutable std::mutex state_mutex_;
  std::condition_variable state_changed_;
  RobotState state_;
  Timestamp state_received_{};
  PoseHistory history_;
  std::vector<std::int64_t> latencies_ns_;  // a ring, allocated once
  std::size_t latency_next_ = 0;
  std::size_t latency_count_ = 0;
  std::int64_t latency_max_ns_ = 0;
  // The link's counters: atomics, so that the cycle thread never blocks on them and never loses a
  // count to a busy lock.
  std::atomic<std::uint64_t> connections_{0}, refused_peers_{0}, silences_{0}, overflows_{0};
  // Gaps: a <Rob> more than 2.5 cycles after the one before (on the cell clock), the longest one.
  std::atomic<std::uint64_t> gaps_{0};
  std::atomic<std::int64_t> longest_gap_ns_{0};
  std::atomic<std::uint64_t> frames_{0}, answered_{0}, empty_frames_{0}, malformed_{0}, skipped_{0},
      ipoc_backwards_{0}, send_failures_{0};

  // The cycle's log lines: a fixed ring the housekeeping thread drains into spdlog.
  static constexpr std::size_t kEvents = 64;
  std::mutex events_mutex_;
  struct EventLine {
    bool warning = false;
    std::array<char, 200> text{};
  };
  std::array<EventLine, kEvents> events_{};
  std::size_t events_head_ = 0, events_count_ = 0;
  std::atomic<std::uint64_t> events_dropped_{0};
};

KukaRobotConfig KukaRobotConfig::From(const CellConfig& cfg) {
  KukaRobotConfig c;
  c.link = cfg.robot.kuka;
  c.X_FlangeTcp = cfg.calibration.X_FlangeTcp;
  c.safety = cfg.safety;
  c.home = cfg.robot.home;
  c.lin_speed_mps = cfg.robot.speeds.lin_speed_mps;
  c.pose_history = cfg.robot.pose_history;
  return c;
}

KukaRobot::KukaRobot(std::string name, KukaRobotConfig config, std::shared_ptr<const Clock> clock)
    : Robot(std::move(name)), impl_(std::make_unique<Impl>(std::move(config), std::move(clock))) {}

const Kr5Kinematics& KukaRobot::Kinematics() const { return impl_->kinematics_; }
int KukaRobot::Port() const { return impl_->port_.load(); }
bool KukaRobot::Connected() const { return impl_->connected_.load(); }
std::chrono::milliseconds KukaRobot::Silence() const { return impl_->silence_; }

KukaRobot::~KukaRobot() { ShutdownNoThrow(); }

void KukaRobot::OnConfigure() {
  const KukaLinkConfig& link = impl_->config_.link;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(link.port));
  if (::inet_pton(AF_INET, link.listen_address.c_str(), &addr.sin_addr) != 1) {
    throw DeviceError(Name() + ": robot.kuka.listen_address '" + link.listen_address +
                      "' is not an IPv4 address");
  }
  sockaddr_in peer{};
  if (::inet_pton(AF_INET, link.controller_address.c_str(), &peer.sin_addr) != 1) {
    throw DeviceError(Name() + ": robot.kuka.controller_address '" + link.controller_address +
                      "' is not an IPv4 address");
  }
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw DeviceError(Name() + ": cannot open a socket: " + std::strerror(errno));
  const int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || ::listen(fd, 2) != 0) {
    const int e = errno;
    ::close(fd);
    throw DeviceError(Name() + ": cannot listen on " + link.listen_address + ":" +
                      std::to_string(link.port) + ": " + std::strerror(e));
  }
  socklen_t len = sizeof addr;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  impl_->server_ = fd;
  impl_->port_ = ntohs(addr.sin_port);
  impl_->running_ = true;
  impl_->cycle_ = std::thread([this] { CycleLoop(); });
  impl_->housekeeping_ = std::thread([this] {
    while (impl_->running_) {
      DrainEvents();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    DrainEvents();
  });
  spdlog::info("{}: listening on {}:{} for the controller at {}", Name(), link.listen_address,
               impl_->port_.load(), link.controller_address);
}

void KukaRobot::OnActivate() {}

void KukaRobot::OnDeactivate() {
  Stop();
  SetTarget(Target{});  // command 0: the program waits
}

void KukaRobot::OnCleanup() {
  impl_->running_ = false;
  if (impl_->cycle_.joinable()) impl_->cycle_.join();
  if (impl_->housekeeping_.joinable()) impl_->housekeeping_.join();
  if (impl_->server_ >= 0) ::close(impl_->server_);
  impl_->server_ = -1;
  const KukaLinkStats s = LinkStats();
  spdlog::info(
      "{}: closed; {} connections, {} frames, {} answered, {} malformed, {} skipped, "
      "{} empty, {} silences, {} refused",
      Name(), s.connections, s.frames, s.answered, s.malformed, s.skipped, s.empty_frames,
      s.silences, s.refused_peers);
}

void KukaRobot::Event(bool warning, const char* format, ...) {
  std::unique_lock lock(impl_->events_mutex_, std::try_to_lock);
  if (!lock.owns_lock() || impl_->events_count_ == Impl::kEvents) {
    ++impl_->events_dropped_;  // a lost log line, never a late answer
    return;
  }
  Impl::EventLine& line =
      impl_->events_[(impl_->events_head_ + impl_->events_count_) % Impl::kEvents];
  line.warning = warning;
  va_list args;
  va_start(args, format);
  std::vsnprintf(line.text.data(), line.text.size(), format, args);
  va_end(args);
  ++impl_->events_count_;
}

void KukaRobot::DrainEvents() {
  std::array<Impl::EventLine, Impl::kEvents> lines;
  std::size_t n = 0;
  std::uint64_t dropped = 0;
  {
    std::lock_guard lock(impl_->events_mutex_);
    for (; n < impl_->events_count_; ++n)
      lines[n] = impl_->events_[(impl_->events_head_ + n) % Impl::kEvents];
    impl_->events_head_ = (impl_->events_head_ + impl_->events_count_) % Impl::kEvents;
    impl_->events_count_ = 0;
    dropped = impl_->events_dropped_.exchange(0);
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (lines[i].warning) {
      spdlog::warn("{}: {}", Name(), lines[i].text.data());
    } else {
      spdlog::info("{}: {}", Name(), lines[i].text.data());
    }
  }
  if (dropped) spdlog::warn("{}: {} more link events not logged", Name(), dropped);
}

void KukaRobot::CycleLoop() {
  // Real-time priority when the process may have it (root, or CAP_SYS_NICE): the cycle must
  // answer within the 12 ms whatever perception does on the other core.
  sched_param priority{};
  priority.sched_priority = 40;
  const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &priority);
  if (e != 0) {
    Event(true,
          "the cycle thread runs without real-time priority (%s): give binpick "
          "CAP_SYS_NICE on the cell",
          std::strerror(e));
  } else {
    Event(false, "the cycle thread runs at real-time priority (SCHED_FIFO 40)");
  }
  while (impl_->running_) {
    pollfd p{impl_->server_, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    sockaddr_in peer{};
    socklen_t len = sizeof peer;
    const int client =
        ::accept4(impl_->server_, reinterpret_cast<sockaddr*>(&peer), &len, SOCK_CLOEXEC);
    if (client < 0) continue;
    char text[INET_ADDRSTRLEN] = {};
    ::inet_ntop(AF_INET, &peer.sin_addr, text, sizeof text);
    if (impl_->config_.link.controller_address != text) {
      ::close(client);
      ++impl_->refused_peers_;  // an atomic: the cycle thread takes no blocking lock
      Event(true, "refused a connection from %s: only %s is the controller", text,
            impl_->config_.link.controller_address.c_str());
      continue;
    }
    const int one = 1;
    ::setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    ++impl_->connections_;
    Event(false, "the controller %s connected", text);
    Serve(client, text);
    ::close(client);
    impl_->connected_ = false;
    impl_->state_changed_.notify_all();
  }
}

void KukaRobot::Serve(int client, const std::string& peer) {
  rsi::Framer framer("</Rob>");
  char chunk[4096];
  auto last_frame = std::chrono::steady_clock::now();
  bool first = true;
  std::uint64_t last_ipoc = 0;
  std::optional<Timestamp> last_received;  // of the last answered <Rob>, on the cell clock
  const auto gap_limit = std::chrono::duration_cast<Timestamp>(impl_->config_.link.cycle * 5) / 2;
  while (impl_->running_) {
    pollfd p{client, POLLIN, 0};
    const int ready = ::poll(&p, 1, 5);
    const auto now = std::chrono::steady_clock::now();
    // Silent: nothing, or nothing that frames a <Rob> with an IPOC (garbage, empty documents).
    if (now - last_frame > impl_->silence_) {
      ++impl_->silences_;
      Event(true, "the controller %s sent no <Rob> for %lld ms: closing the link", peer.c_str(),
            static_cast<long long>(
                std::chrono::duration_cast<std::chrono::milliseconds>(now - last_frame).count()));
      return;
    }
    if (ready <= 0) continue;
    const ssize_t n = ::recv(client, chunk, sizeof chunk, MSG_DONTWAIT);
    if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) {
      Event(true, "the controller %s closed the link%s", peer.c_str(),
            framer.Pending() ? " in the middle of a document" : "");
      return;
    }
    if (n < 0) continue;
    const Timestamp received = impl_->clock_->Now();
    if (!framer.Append({chunk, static_cast<std::size_t>(n)})) {
      ++impl_->overflows_;
      Event(true, "more than %zu bytes without </Rob> from %s: dropped as garbage",
            framer.Capacity(), peer.c_str());
    }
    // The newest whole document of this read is answered; older ones are late already.
    rsi::RobFrame newest;
    bool have = false;
    while (auto doc = framer.Next()) {
      rsi::RobFrame f;
      const rsi::ParseStatus s = rsi::ParseRob(*doc, &f);
      if (s == rsi::ParseStatus::kEmpty) {
        ++impl_->empty_frames_;
        if (!first) Event(true, "a <Rob> without IPOC from %s, not answered", peer.c_str());
        continue;
      }
      if (s != rsi::ParseStatus::kOk) {
        ++impl_->malformed_;
        Event(true, "a <Rob> that does not parse (%.*s), not answered: %.*s",
              static_cast<int>(rsi::ToString(s).size()), rsi::ToString(s).data(),
              static_cast<int>(std::min<std::size_t>(doc->size(), 60)), doc->data());
        continue;
      }
      if (have) ++impl_->skipped_;
      newest = f;
      have = true;
    }
    if (!have) continue;
    first = false;
    last_frame = now;
    if (last_received && received - *last_received > gap_limit) {
      // The link was down (or the controller stalled) and is back: what it held came at once.
      const Timestamp gap = received - *last_received;
      ++impl_->gaps_;
      impl_->longest_gap_ns_ =
          std::max<std::int64_t>(impl_->longest_gap_ns_.load(),
                                 std::chrono::duration_cast<std::chrono::nanoseconds>(gap).count());
      Event(true, "no <Rob> from %s for %.0f ms (%.1f cycles), then the link came back",
            peer.c_str(), std::chrono::duration<double, std::milli>(gap).count(),
            std::chrono::duration<double>(gap).count() /
                std::chrono::duration<double>(impl_->config_.link.cycle).count());
    }
    last_received = received;
    if (newest.ipoc <= last_ipoc && last_ipoc != 0) {
      ++impl_->ipoc_backwards_;
      Event(true, "IPOC %llu after %llu: not increasing",
            static_cast<unsigned long long>(newest.ipoc),
            static_cast<unsigned long long>(last_ipoc));
    }
    last_ipoc = newest.ipoc;
    impl_->connected_ = true;
    Answer(client, newest, received, now);
  }
}

void KukaRobot::Answer(int client, const rsi::RobFrame& frame, Timestamp received,
                       std::chrono::steady_clock::time_point read_at) {
  {
    std::unique_lock lock(impl_->target_mutex_, std::try_to_lock);
    static thread_local Target last;
    if (lock.owns_lock()) last = impl_->target_;
    rsi::SenFrame sen;
    sen.pose = last.pose;
    sen.status_bits = last.status_bits;
    sen.turn_bits = last.turn_bits;
    sen.command = last.command;
    sen.parameter = last.parameter;
    sen.speed = last.speed;
    sen.ipoc = frame.ipoc;
    // Only a lock the try took can be released: unlocking a busy one's would throw (EPERM) on
    // the cycle thread and end the process.
    if (lock.owns_lock()) lock.unlock();
    char out[512];
    const std::size_t len = rsi::FormatSen(sen, out);
    const ssize_t sent = ::send(client, out, len, MSG_NOSIGNAL | MSG_DONTWAIT);
    const auto answered = std::chrono::steady_clock::now();
    ++impl_->frames_;
    if (sent != static_cast<ssize_t>(len)) {
      ++impl_->send_failures_;
    } else {
      ++impl_->answered_;
    }
    std::unique_lock state(impl_->state_mutex_, std::try_to_lock);
    if (!state.owns_lock()) return;  // the state is published next cycle
    if (sent == static_cast<ssize_t>(len)) {
      impl_->latencies_ns_[impl_->latency_next_] =
          std::chrono::duration_cast<std::chrono::nanoseconds>(answered - read_at).count();
      impl_->latency_next_ = (impl_->latency_next_ + 1) % impl_->latencies_ns_.size();
      impl_->latency_count_ = std::min(impl_->latency_count_ + 1, impl_->latencies_ns_.size());
      impl_->latency_max_ns_ =
          std::max(impl_->latency_max_ns_,
                   impl_->latencies_ns_[(impl_->latency_next_ + impl_->latencies_ns_.size() - 1) %
                                        impl_->latencies_ns_.size()]);
    }
    impl_->state_.stamp = received;
    impl_->state_.X_BaseTcp = FromArray(frame.pose);
    if (frame.has_axes) {
      for (int i = 0; i < kNumJoints; ++i) impl_->state_.joints[i] = DegToRad(frame.axes_deg[i]);
    }
    impl_->state_.vacuum = frame.vacuum;
    impl_->state_.status = frame.status;
    impl_->state_.fault = IsFault(frame.status);
    impl_->state_received_ = received;
    if (impl_->history_.Empty() || received > impl_->history_.End())
      impl_->history_.Append(received, impl_->state_.X_BaseTcp);
  }
  impl_->state_changed_.notify_all();
}

void KukaRobot::SetTarget(const Target& t) {
  std::lock_guard lock(impl_->target_mutex_);
  impl_->target_ = t;
}

KukaLinkStats KukaRobot::LinkStats() const {
  KukaLinkStats s;
  s.frames = impl_->frames_.load();
  s.answered = impl_->answered_.load();
  s.empty_frames = impl_->empty_frames_.load();
  s.malformed = impl_->malformed_.load();
  s.skipped = impl_->skipped_.load();
  s.ipoc_backwards = impl_->ipoc_backwards_.load();
  s.send_failures = impl_->send_failures_.load();
  s.connections = impl_->connections_.load();
  s.refused_peers = impl_->refused_peers_.load();
  s.silences = impl_->silences_.load();
  s.gaps = impl_->gaps_.load();
  s.longest_gap = std::chrono::duration_cast<std::chrono::milliseconds>(
      std::chrono::nanoseconds(impl_->longest_gap_ns_.load()));
  s.overflows = impl_->overflows_.load();
  return s;
}

bool KukaRobot::WaitConnected(std::chrono::milliseconds timeout, std::uint64_t answers) const {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!(Connected() && LinkStats().answered >= answers)) {
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

LatencySummary KukaRobot::Latency() const {
  std::vector<std::int64_t> v;
  {
    std::lock_guard lock(impl_->state_mutex_);
    v.assign(impl_->latencies_ns_.begin(),
             impl_->latencies_ns_.begin() + static_cast<std::ptrdiff_t>(impl_->latency_count_));
  }
  LatencySummary s;
  s.count = v.size();
  if (v.empty()) return s;
  {
    std::lock_guard lock(impl_->state_mutex_);
    s.max = std::chrono::nanoseconds(impl_->latency_max_ns_);
  }
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) {
    return std::chrono::nanoseconds(
        v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))]);
  };
  s.p50 = at(0.50);
  s.p99 = at(0.99);
  return s;
}

RobotState KukaRobot::LatestState() const {
  if (State() == LifecycleState::kUnconfigured) {
    throw LifecycleError(Name() + ": LatestState needs the robot configured");
  }
  std::lock_guard lock(impl_->state_mutex_);
  return impl_->state_;
}

PoseHistory KukaRobot::PosesBetween(Timestamp begin, Timestamp end) const {
  std::lock_guard lock(impl_->state_mutex_);
  return impl_->history_.Between(begin, end);
}

void KukaRobot::Stop() {
  if (!impl_->executing_) return;  // nothing runs: nothing to stop
  impl_->stop_requested_ = true;
  impl_->state_changed_.notify_all();
}

std::optional<std::string> KukaRobot::Check(const Pose& X_BaseTcp, const Joints& near) const {
  const Result<Joints> q = PlanTarget(impl_->config_.safety, impl_->kinematics_, X_BaseTcp, near);
  if (q) return std::nullopt;
  return q.Error();
}

CommandResult KukaRobot::Execute(const RobotCommand& command, std::chrono::milliseconds timeout) {
  RequireActive("Execute");
  // From here a Stop() counts, also one that comes while the targets are being checked.
  const Running running(impl_->executing_, impl_->stop_requested_);
  const RobotState now = LatestState();
  CommandResult refused;
  refused.status = CommandStatus::kRefused;
  refused.state = now;
  const auto refuse = [&](std::string why) {
    refused.detail = std::move(why);
    return refused;
  };
  // Every pose the command visits, checked before anything is sent.
  const CommandPath path = PathOf(command);
  if (!path.invalid.empty()) return refuse(path.invalid);
  if (std::holds_alternative<HomeCommand>(command) &&
      !impl_->kinematics_.Limits().Contains(impl_->config_.home))
    return refuse("the home position is outside the joint limits");
  for (const Pose& X : path.visits) {
    if (const std::optional<std::string> why = Check(X, now.joints)) return refuse(*why);
  }
  // Where the arm must stand when the robot reports done: the last pose of the motion.
  std::optional<Pose> done_at;
  if (std::holds_alternative<HomeCommand>(command)) {
    done_at = impl_->kinematics_.Forward(impl_->config_.home);
  } else if (std::holds_alternative<ScanCommand>(command)) {
    done_at = path.visits.back();
  } else if (!path.visits.empty()) {
    done_at = path.visits.front();  // a camera pose; a pick's and a drop's retreat
  }
  // What the program reads: the command's pose (the last it visits, but a scan's start), the
  // parameter [9] and the speed [10].
  Target t;
  t.pose = KukaArray(path.visits.empty() ? now.X_BaseTcp : path.visits.back());
  const double lin_mm_s = impl_->config_.lin_speed_mps * 1e3;
  if (const auto* c = std::get_if<ScanCommand>(&command)) {
    t.pose = KukaArray(c->X_BaseTcp_start);
    t.parameter = c->length_m * 1e3;
    t.speed = c->speed_mps * 1e3;
  } else if (const auto* pick = std::get_if<PickCommand>(&command)) {
    t.parameter = pick->approach_m * 1e3;
    t.speed = lin_mm_s;
  } else if (const auto* drop = std::get_if<DropCommand>(&command)) {
    t.parameter = drop->approach_m * 1e3;
    t.speed = lin_mm_s;
  }
  // The configuration of the PTP's target (the first pose visited), as checked above.
  if (!path.visits.empty()) {
    if (const Result<Joints> q = PlanTarget(impl_->config_.safety, impl_->kinematics_,
                                            path.visits.front(), now.joints)) {
      const StatusTurn st = StatusTurnOf(impl_->kinematics_, *q);
      t.status_bits = st.status;
      t.turn_bits = st.turn;
    }
  }
  return Handshake(CodeOf(command), t, timeout, done_at);
}

CommandResult KukaRobot::Handshake(kuka::Command code, const Target& target,
                                   std::chrono::milliseconds timeout,
                                   const std::optional<Pose>& done_at) {
  const int c = static_cast<int>(code);
  CommandResult r;
  // Timeouts on the cell clock (hw::Robot): host time on the cell, simulated time in the twin.
  const Timestamp deadline = impl_->clock_->Now() + std::chrono::duration_cast<Timestamp>(timeout);
  const auto fresh = [&] {
    std::lock_guard lock(impl_->state_mutex_);
    return impl_->connected_.load() &&
           impl_->clock_->Now() - impl_->state_received_ < impl_->silence_;
  };
  const auto finish = [&](CommandStatus status, std::string detail) {
    Target idle = target;
    idle.command = 0;
    SetTarget(idle);
    r.status = status;
    r.detail = std::move(detail);
    if (status == CommandStatus::kStopped || status == CommandStatus::kTimeout) {
      // The program answers the 0 with its fault a cycle or two later: wait for it (ten cycles
      // at most), so that the state returned shows it and AcknowledgeFault finds it.
      std::unique_lock lock(impl_->state_mutex_);
      impl_->state_changed_.wait_for(lock, impl_->silence_, [&] {
        return !impl_->connected_.load() ||
               (impl_->state_.status != c && impl_->state_.status != c + 1);
      });
    }
    r.state = LatestState();
    r.vacuum_lost = r.state.status == kuka::kStatusVacuumLost;
    return r;
  };
  // Waits until `done(state)` holds; a status outside `allowed`, a lost link, the timeout and
  // Stop() end the wait with the reason.
  const auto wait = [&](auto done, const std::vector<int>& allowed,
                        const char* stage) -> std::optional<CommandResult> {
    std::unique_lock lock(impl_->state_mutex_);
    for (;;) {
      if (done(impl_->state_)) return std::nullopt;
      const int s = impl_->state_.status;
      if (std::find(allowed.begin(), allowed.end(), s) == allowed.end()) {
        lock.unlock();
        return finish(CommandStatus::kFault,
                      std::string(kuka::ToString(code)) + ": the robot reported status " +
                          std::to_string(s) + " " + stage +
                          (IsFault(s) ? " (a fault; it holds still)" : " (not expected)"));
      }
      if (impl_->stop_requested_) {
        lock.unlock();
        return finish(CommandStatus::kStopped, "stopped on request; the robot holds still");
      }
      if (!impl_->connected_.load() ||
          impl_->clock_->Now() - impl_->state_received_ > impl_->silence_) {
        lock.unlock();
        return finish(
            CommandStatus::kDisconnected,
            std::string(kuka::ToString(code)) + ": the link to the controller was lost " + stage);
      }
      if (impl_->clock_->Now() > deadline) {
        lock.unlock();
        return finish(CommandStatus::kTimeout,
                      std::string(kuka::ToString(code)) + ": no answer " + stage + " within " +
                          std::to_string(timeout.count()) + " ms; told the robot to stop");
      }
      impl_->state_changed_.wait_for(lock, std::chrono::milliseconds(20));
    }
  };
  if (!fresh()) {
    return finish(CommandStatus::kDisconnected, "the controller is not connected (it connects to " +
                                                    impl_->config_.link.listen_address + ":" +
                                                    std::to_string(impl_->port_.load()) + " from " +
                                                    impl_->config_.link.controller_address + ")");
  }
  // Before the command, the robot is idle; only a fault's acknowledgement starts from a fault.
  std::vector<int> before_ack = {0, c, c + 1};
  {
    const RobotState s = LatestState();
    if (s.status != 0 && code != kuka::Command::kAcknowledgeFault) {
      return finish(CommandStatus::kFault, std::string(kuka::ToString(code)) +
                                               ": the robot is not idle (status " +
                                               std::to_string(s.status) + ")");
    }
    if (code == kuka::Command::kAcknowledgeFault) before_ack.push_back(s.status);
  }
  if (impl_->stop_requested_) {
    return finish(CommandStatus::kStopped, "stopped on request before the command was sent");
  }
  Target t = target;
  t.command = c;
  SetTarget(t);
  if (auto e = wait([&](const RobotState& s) { return s.status == c || s.status == c + 1; },
                    before_ack, "before acknowledging")) {
    return *e;
  }
  r.acknowledged = LatestState().stamp;
  if (auto e = wait([&](const RobotState& s) { return s.status == c + 1; }, {c, c + 1},
                    "while performing")) {
    return *e;
  }
  r.done = LatestState().stamp;
  if (done_at) {
    const Pose at = LatestState().X_BaseTcp;
    const double off_m = (at.translation() - done_at->translation()).norm();
    const double off_rad = Eigen::AngleAxisd(at.linear().transpose() * done_at->linear()).angle();
    if (off_m > kDonePositionTolerance_m || off_rad > kDoneAngleTolerance_rad) {
      char text[200];
      std::snprintf(text, sizeof text,
                    "%s: the robot reported done %.1f mm and %.2f deg from the commanded pose "
                    "(it must stand there: is the program's done after an advance-run stop?)",
                    std::string(kuka::ToString(code)).c_str(), off_m * 1e3, hw::RadToDeg(off_rad));
      return finish(CommandStatus::kFault, text);
    }
  }
  Target idle = t;
  idle.command = 0;
  SetTarget(idle);
  if (auto e = wait([](const RobotState& s) { return s.status == 0; }, {c + 1, 0},
                    "after done, before returning to idle")) {
    return *e;
  }
  r.status = CommandStatus::kDone;
  r.state = LatestState();
  return r;
}

Result<Done> KukaRobot::AcknowledgeFault() {
  RequireActive("AcknowledgeFault");
  const Running running(impl_->executing_, impl_->stop_requested_);
  if (!LatestState().fault) return Done{};
  Target t;
  t.pose = KukaArray(LatestState().X_BaseTcp);
  const CommandResult r = Handshake(kuka::Command::kAcknowledgeFault, t, std::chrono::seconds(5));
  if (!r.Ok()) return Result<Done>::Fail(r.detail);
  return Done{};
}

}  // namespace binpick::hw

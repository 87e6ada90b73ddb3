#include "ui_bridge.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <limits>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>

#include <spdlog/spdlog.h>

#include <binpick/hw/kr5.hpp>
#include <binpick/hw/png.hpp>
#include <binpick/hw/pose.hpp>

namespace binpick::control::internal {

namespace {

nlohmann::json Mm(const Eigen::Vector3d& p_m) {
  return {p_m.x() * 1e3, p_m.y() * 1e3, p_m.z() * 1e3};
}

nlohmann::json PoseJson(const hw::Pose& X) {
  const hw::KukaPose k = hw::ToKuka(X);
  return {{"xyz_mm", {k.x_mm, k.y_mm, k.z_mm}}, {"abc_deg", {k.a_deg, k.b_deg, k.c_deg}}};
}

std::string_view SeenName(perception::SurfaceKind k) {
  switch (k) {
    case perception::SurfaceKind::kEnd:
      return "end";
    case perception::SurfaceKind::kSide:
      return "side";
    case perception::SurfaceKind::kEndAndSide:
      return "end and side";
  }
  return "?";
}

// A grey image scaled down by `f` (the mean of each f x f block).
hw::Image ScaleDown(const hw::Image& in, int f) {
  if (f <= 1) return in;
  hw::Image out;
  out.width = in.width / f;
  out.height = in.height / f;
  out.stamp = in.stamp;
  out.frame_id = in.frame_id;
  out.pixels.resize(static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height));
  for (int y = 0; y < out.height; ++y) {
    for (int x = 0; x < out.width; ++x) {
      int sum = 0;
      for (int dy = 0; dy < f; ++dy)
        for (int dx = 0; dx < f; ++dx) sum += in.At(x * f + dx, y * f + dy);
      out.pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(out.width) +
                 static_cast<std::size_t>(x)] = static_cast<std::uint8_t>(sum / (f * f));
    }
  }
  return out;
}

// An image for the page: scaled down by `f`, as a PNG in base64, with its size.
nlohmann::json ImageJson(const hw::Image& image, int f) {
  const hw::Image small = ScaleDown(image, f);
  return {{"png_base64", Base64(hw::EncodePng(small.pixels, small.width, small.height, 1))},
          {"width_px", small.width},
          {"height_px", small.height},
          {"scale", 1.0 / f}};
}

}  // namespace

std::vector<Eigen::Vector3f> DecimateCloud(const std::vector<Eigen::Vector3f>& points_m,
                                           std::size_t max_points, double* cell_m) {
  double cell = 0.001;
  std::vector<Eigen::Vector3f> out;
  if (points_m.empty() || max_points == 0) {
    if (cell_m) *cell_m = cell;
    return out;
  }
  Eigen::Vector2f lo(std::numeric_limits<float>::max(), std::numeric_limits<float>::max());
  Eigen::Vector2f hi = -lo;
  for (const Eigen::Vector3f& p : points_m) {
    if (!p.allFinite()) continue;
    lo = lo.cwiseMin(p.head<2>());
    hi = hi.cwiseMax(p.head<2>());
  }
  if (lo.x() > hi.x()) {
    if (cell_m) *cell_m = cell;
    return out;
  }
  for (;;) {
    const double span_x = static_cast<double>(hi.x() - lo.x());
    const double span_y = static_cast<double>(hi.y() - lo.y());
    // At most 4 million cells whatever the cloud's extent.
    while ((span_x / cell + 1) * (span_y / cell + 1) > 4e6) cell *= 1.5;
    const auto nx = static_cast<std::size_t>(span_x / cell) + 1;
    const auto ny = static_cast<std::size_t>(span_y / cell) + 1;
    std::vector<int> best(nx * ny, -1);
    for (std::size_t i = 0; i < points_m.size(); ++i) {
      const Eigen::Vector3f& p = points_m[i];
      if (!p.allFinite()) continue;
      const auto ix = std::min(nx - 1, static_cast<std::size_t>((p.x() - lo.x()) / cell));
      const auto iy = std::min(ny - 1, static_cast<std::size_t>((p.y() - lo.y()) / cell));
      int& b = best[iy * nx + ix];
      if (b < 0 || points_m[static_cast<std::size_t>(b)].z() < p.z()) b = static_cast<int>(i);
    }
    out.clear();
    for (const int b : best)
      if (b >= 0) out.push_back(points_m[static_cast<std::size_t>(b)]);
    if (out.size() <= max_points) break;
    cell *=
        std::max(1.1, std::sqrt(static_cast<double>(out.size()) / static_cast<double>(max_points)));
  }
  if (cell_m) *cell_m = cell;
  return out;
}

std::string CloudFrame(const std::vector<Eigen::Vector3f>& points_m) {
  const auto n = static_cast<std::uint32_t>(points_m.size());
  std::string frame(8 + 12 * static_cast<std::size_t>(n), '\0');
  std::memcpy(frame.data(), "BPC1", 4);
  std::memcpy(frame.data() + 4, &n, 4);
  char* at = frame.data() + 8;
  for (const Eigen::Vector3f& p : points_m) {
    const float mm[3] = {p.x() * 1e3f, p.y() * 1e3f, p.z() * 1e3f};
    std::memcpy(at, mm, 12);
    at += 12;
  }
  return frame;
}

std::string Base64(std::string_view bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = static_cast<unsigned char>(bytes[i]) << 16 |
                       static_cast<unsigned char>(bytes[i + 1]) << 8 |
                       static_cast<unsigned char>(bytes[i + 2]);
    out += kAlphabet[v >> 18 & 63];
    out += kAlphabet[v >> 12 & 63];
    out += kAlphabet[v >> 6 & 63];
    out += kAlphabet[v & 63];
  }
  if (const std::size_t rest = bytes.size() - i; rest > 0) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (rest == 2) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kAlphabet[v >> 18 & 63];
    out += kAlphabet[v >> 12 & 63];
    out += rest == 2 ? kAlphabet[v >> 6 & 63] : '=';
    out += '=';
  }
  return out;
}

// ---- The bridge --------------------------------------------------------------------------------

struct UiBridge::Impl {
  UiHub& hub;
  hw::CellConfig cfg;
  Options options;
  hw::Kr5Kinematics kinematics;
  // The robot followed; robot_mutex is held while the worker asks it, so that FollowRobot(nullptr)
  // returns only once the robot is no longer used.
  std::mutex robot_mutex;
  hw::Robot* robot = nullptr;
  std::atomic<const CellController*> controller{nullptr};

  // Slots the controller's thread fills and the worker empties (under `mutex`).
  std::mutex mutex;
  std::condition_variable changed;
  bool quit = false;
  std::optional<hw::Image> boat_image;
  struct TubeView {
    hw::Image image;
    perception::TubeMouth mouth;
    bool clear = true;
    bool first = false;
  };
  std::optional<TubeView> tube_view;
  std::optional<std::vector<Eigen::Vector3f>> cloud;
  std::size_t cloud_points = 0;
  std::optional<std::vector<perception::Detection>> detections;
  std::optional<GraspPlan> grasp;
  int scans = 0;
  // The state, kept here and published whole.
  nlohmann::json counters = nlohmann::json::object();
  std::string state = "Home";
  std::vector<double> cycle_times_s;
  double last_placed_s = 0.0;
  int placed = 0;
  double total_s = 0.0;
  bool finished = false;
  bool cleared = false;
  std::string stop_reason;
  std::optional<int> pellets_left;
  int scan_detections = 0;  // the cell's estimate of what is left: the last scan's, less placed
  int placed_at_scan = 0;
  bool state_dirty = true;
  std::vector<std::string> log;
  std::size_t log_seen = 0;  // of the controller's report.log
  bool log_dirty = false;
  std::optional<nlohmann::json> report;
  std::optional<nlohmann::json> idle;

  // Flush(): handed (each record counts one), published (what the worker took has gone out).
  std::uint64_t handed = 0;
  std::uint64_t published = 0;
  std::condition_variable flushed;

  std::thread worker;

  Impl(UiHub& h, const hw::CellConfig& c, Options o)
      : hub(h), cfg(c), options(std::move(o)), kinematics(c.calibration.X_FlangeTcp) {}

  void PublishCell() {
    const auto& b = cfg.boat;
    const auto& t = cfg.tube;
    nlohmann::json cell = {
        {"mode", options.mode},
        {"name", cfg.name},
        {"config", cfg.source.string()},
        {"boat",
         {{"pose", PoseJson(b.X_BaseBoat)},
          {"interior_length_mm", b.interior_length_m * 1e3},
          {"interior_width_mm", b.interior_width_m * 1e3},
          {"wall_height_mm", b.wall_height_m * 1e3},
          {"wall_thickness_mm", b.wall_thickness_m * 1e3}}},
        {"tube",
         {{"pose", PoseJson(t.X_BaseTube)},
          {"inner_diameter_mm", t.inner_diameter_m * 1e3},
          {"length_mm", t.length_m * 1e3}}},
        {"pellet",
         {{"diameter_mm", cfg.pellet.diameter_m * 1e3}, {"length_mm", cfg.pellet.length_m * 1e3}}},
        {"gripper", {{"rod_diameter_mm", cfg.gripper.rod_diameter_m * 1e3}}},
        {"workspace",
         {{"min_mm", Mm(cfg.safety.workspace_min)}, {"max_mm", Mm(cfg.safety.workspace_max)}}}};
    hub.Publish("cell", DumpJson(cell));
  }

  nlohmann::json RobotJson(const hw::Joints& q, bool vacuum, double stamp_s) const {
    const auto frames = kinematics.LinkFrames(q);
    nlohmann::json origins = nlohmann::json::array();
    for (const hw::Pose& X : frames) origins.push_back(Mm(X.translation()));
    const hw::Pose X_BaseTcp = kinematics.Forward(q);
    origins.push_back(Mm(X_BaseTcp.translation()));
    const auto deg = hw::JointsToDegrees(q);
    return {{"joints_deg", deg},
            {"tcp", PoseJson(X_BaseTcp)},
            {"tcp_axis",
             {X_BaseTcp.linear()(0, 2), X_BaseTcp.linear()(1, 2), X_BaseTcp.linear()(2, 2)}},
            {"frames_mm", origins},
            {"vacuum", vacuum},
            {"stamp_s", stamp_s}};
  }

  nlohmann::json StateJson() const {  // mutex held
    nlohmann::json c = counters;
    if (pellets_left) {
      c["pellets_left"] = *pellets_left;
    } else if (scans > 0) {
      c["pellets_left"] = std::max(0, scan_detections - (placed - placed_at_scan));
      c["pellets_left_estimated"] = true;
    } else {
      c["pellets_left"] = nullptr;
    }
    // As report.json's cycle_time_s_mean: the run's time over the pellets placed.
    const double mean = placed > 0 ? total_s / placed : 0.0;
    const CellController* ctl = controller.load();
    return {{"state", state},
            {"pause_requested", ctl ? ctl->PauseRequested() : false},
            {"paused", ctl ? ctl->Waiting() : false},
            {"finished", finished},
            {"cleared", cleared},
            {"stop_reason", stop_reason},
            {"elapsed_s", total_s},
            {"counters", c},
            {"cycle_s_mean", mean},
            {"pellets_per_hour", total_s > 0 ? placed / total_s * 3600.0 : 0.0},
            {"cycle_times_s", cycle_times_s}};
  }

  void Work() {
    using clock = std::chrono::steady_clock;
    hw::Joints last_q = hw::Joints::Constant(std::numeric_limits<double>::quiet_NaN());
    bool last_vacuum = false;
    auto last_robot = clock::now() - std::chrono::hours(1);
    auto last_state = last_robot;
    bool last_paused = false;
    std::unique_lock lock(mutex);
    for (;;) {
      changed.wait_for(lock, std::chrono::milliseconds(50));
      const bool stop = quit;
      const std::uint64_t taking = handed;
      // Take what is there; the work is done without the lock.
      std::optional<hw::Image> boat = std::move(boat_image);
      boat_image.reset();
      std::optional<TubeView> tube = std::move(tube_view);
      tube_view.reset();
      std::optional<std::vector<Eigen::Vector3f>> points = std::move(cloud);
      cloud.reset();
      std::optional<std::vector<perception::Detection>> dets = std::move(detections);
      detections.reset();
      std::optional<GraspPlan> g = std::move(grasp);
      grasp.reset();
      std::optional<nlohmann::json> rep = std::move(report);
      report.reset();
      std::optional<nlohmann::json> idle_now = std::move(idle);
      idle.reset();
      const CellController* ctl = controller.load();
      const bool paused = ctl && ctl->Waiting();
      std::optional<std::string> state_text;
      if ((state_dirty || paused != last_paused) &&
          (clock::now() - last_state > std::chrono::milliseconds(100) || stop || finished)) {
        state_text = DumpJson(StateJson());
        state_dirty = false;
        last_paused = paused;
        last_state = clock::now();
      }
      std::optional<std::string> log_text;
      if (log_dirty) {
        log_text = DumpJson(nlohmann::json{{"lines", log}});
        log_dirty = false;
      }
      const int scan_index = scans;
      const std::size_t points_before = cloud_points;
      lock.unlock();

      try {
        std::optional<hw::RobotState> latest;
        {
          std::lock_guard robot_lock(robot_mutex);
          if (robot) latest = robot->LatestState();
        }
        if (latest) {
          const hw::RobotState& s = *latest;
          const bool moved = !((s.joints - last_q).cwiseAbs().maxCoeff() < 1e-7);
          // On every move (at most every 40 ms), and once a second when it stands: a page can
          // tell an arm that holds still from a stream that stopped.
          const auto since = clock::now() - last_robot;
          if (((moved || s.vacuum != last_vacuum) && since > std::chrono::milliseconds(40)) ||
              since > std::chrono::seconds(1)) {
            hub.Publish("robot", DumpJson(RobotJson(s.joints, s.vacuum, hw::ToSeconds(s.stamp))));
            last_q = s.joints;
            last_vacuum = s.vacuum;
            last_robot = clock::now();
          }
        }
        if (points) {
          double cell_m = 0;
          const std::vector<Eigen::Vector3f> shown =
              DecimateCloud(*points, options.max_cloud_points, &cell_m);
          hub.Publish("cloud", CloudFrame(shown), true);
          hub.Publish("scan", nlohmann::json{{"scan", scan_index},
                                             {"points", points_before},
                                             {"points_shown", shown.size()},
                                             {"cell_mm", cell_m * 1e3}}
                                  .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
        }
        if (dets) {
          nlohmann::json items = nlohmann::json::array();
          for (const perception::Detection& d : *dets) {
            items.push_back(
                {{"rank", d.rank},
                 {"posture", std::string(hw::ToString(d.posture))},
                 {"seen", std::string(SeenName(d.seen))},
                 {"centre_mm", Mm(d.centre_Base)},
                 {"axis", {d.axis_Base.x(), d.axis_Base.y(), d.axis_Base.z()}},
                 {"grasp_mm", Mm(d.grasp_Base)},
                 {"approach", {d.approach_Base.x(), d.approach_Base.y(), d.approach_Base.z()}},
                 {"top_mm", d.top_m * 1e3},
                 {"confidence", d.confidence}});
          }
          hub.Publish("detections",
                      DumpJson(nlohmann::json{{"scan", scan_index}, {"items", items}}));
        }
        if (g) {
          const hw::Pose& X = g->X_BaseTcp_grasp;
          const Eigen::Vector3d above = X.translation() - X.linear().col(2) * g->approach_m;
          hub.Publish("grasp", nlohmann::json{{"rank", g->detection.rank},
                                              {"centre_mm", Mm(g->detection.centre_Base)},
                                              {"grasp", PoseJson(X)},
                                              {"grasp_mm", Mm(X.translation())},
                                              {"approach_from_mm", Mm(above)},
                                              {"approach_mm", g->approach_m * 1e3},
                                              {"tilt_deg", g->tilt_deg}}
                                   .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
        }
        if (boat) {
          nlohmann::json j = ImageJson(*boat, options.image_scale_down);
          j["frame_id"] = boat->frame_id;
          hub.Publish("camera", DumpJson(j));
        }
        if (tube) {
          const double k = 1.0 / options.image_scale_down;
          nlohmann::json j = ImageJson(tube->image, options.image_scale_down);
          j.update({{"first_view", tube->first},
                    {"clear", tube->clear},
                    {"mouth",
                     {{"found", tube->mouth.found},
                      {"why_not", tube->mouth.why_not},
                      {"centre_px", {tube->mouth.centre_px.x() * k, tube->mouth.centre_px.y() * k}},
                      {"radius_px", tube->mouth.radius_px * k},
                      {"centre_mm", Mm(tube->mouth.centre_Base)},
                      {"offset_mm", tube->mouth.offset_m * 1e3}}}});
          hub.Publish("tube", DumpJson(j));
        }
        if (log_text) hub.Publish("log", std::move(*log_text));
        if (state_text) hub.Publish("state", std::move(*state_text));
        if (idle_now) hub.Publish("idle", DumpJson(*idle_now));
        if (rep) hub.Publish("report", DumpJson(*rep));
      } catch (const std::exception& e) {
        spdlog::warn("ui: a record for the page failed: {}", e.what());
      }
      lock.lock();
      published = taking;
      flushed.notify_all();
      if (stop) return;
    }
  }

  void Progress(const ClearReport& r, CellState s, const std::function<int()>& left) {
    // The controller's thread: counts and new log lines copied, the rest is the worker's.
    std::optional<int> now_left;
    if (left && (r.pellets_removed != placed || r.scans != scans || !pellets_left))
      now_left = left();
    std::lock_guard lock(mutex);
    state = std::string(ToString(s));
    counters = {{"placed", r.pellets_removed},
                {"attempts", r.attempts},
                {"picks", r.picks},
                {"seal_failures", r.seal_failures},
                {"lost_in_transit", r.lost_in_transit},
                {"scans", r.scans},
                {"hypotheses", r.hypotheses},
                {"grasps_rejected", r.grasps_rejected},
                {"pauses", r.pauses}};
    while (placed < r.pellets_removed) {
      ++placed;
      cycle_times_s.push_back(r.total_s - last_placed_s);
      last_placed_s = r.total_s;
    }
    total_s = r.total_s;
    if (now_left) pellets_left = now_left;
    for (; log_seen < r.log.size(); ++log_seen) {
      log.push_back(r.log[log_seen]);
      log_dirty = true;
    }
    if (log.size() > 300) log.erase(log.begin(), log.end() - 300);
    state_dirty = true;
    ++handed;
    changed.notify_one();
  }
};

UiBridge::UiBridge(UiHub& hub, const hw::CellConfig& cfg, Options options)
    : impl_(std::make_unique<Impl>(hub, cfg, std::move(options))) {
  impl_->PublishCell();
  const nlohmann::json home = impl_->RobotJson(cfg.robot.home, false, 0.0);
  hub.Publish("robot", DumpJson(home));
  impl_->worker = std::thread([this] { impl_->Work(); });
}

UiBridge::~UiBridge() {
  {
    std::lock_guard lock(impl_->mutex);
    impl_->quit = true;
  }
  impl_->changed.notify_one();
  impl_->worker.join();
}

void UiBridge::FollowRobot(hw::Robot* robot) {
  std::lock_guard lock(impl_->robot_mutex);
  impl_->robot = robot;
}
void UiBridge::Controller(const CellController* controller) {
  // Under the worker's lock: once this returns, no call on the old controller is under way.
  std::lock_guard lock(impl_->mutex);
  impl_->controller = controller;
}

ClearObserver UiBridge::Wrap(ClearObserver inner, std::function<int()> pellets_left) {
  Impl* impl = impl_.get();
  ClearObserver o = inner;
  o.progress = [impl, inner, pellets_left](const ClearReport& r, CellState s) {
    if (inner.progress) inner.progress(r, s);
    impl->Progress(r, s, pellets_left);
  };
  o.scanned = [impl, inner](const perception::Cloud& c, const perception::DetectResult& d) {
    if (inner.scanned) inner.scanned(c, d);
    std::lock_guard lock(impl->mutex);
    impl->cloud = c.points_m;  // a copy, decimated by the worker
    impl->cloud_points = c.points_m.size();
    impl->detections = d.detections;
    ++impl->scans;
    impl->scan_detections = static_cast<int>(d.detections.size());
    impl->placed_at_scan = impl->placed;
    impl->state_dirty = true;
    ++impl->handed;
    impl->changed.notify_one();
  };
  o.boat_image = [impl, inner](const hw::Image& image) {
    if (inner.boat_image) inner.boat_image(image);
    std::lock_guard lock(impl->mutex);
    impl->boat_image = image;
    ++impl->handed;
    impl->changed.notify_one();
  };
  o.tube_located = [impl, inner](const hw::Image& image, const perception::TubeMouth& m) {
    if (inner.tube_located) inner.tube_located(image, m);
    std::lock_guard lock(impl->mutex);
    impl->tube_view = Impl::TubeView{image, m, m.found, true};
    ++impl->handed;
    impl->changed.notify_one();
  };
  o.tube_checked = [impl, inner](const hw::Image& image, const perception::TubeMouth& m,
                                 const perception::ImageChange& change, bool clear) {
    if (inner.tube_checked) inner.tube_checked(image, m, change, clear);
    std::lock_guard lock(impl->mutex);
    impl->tube_view = Impl::TubeView{image, m, clear, false};
    ++impl->handed;
    impl->changed.notify_one();
  };
  o.grasp_planned = [impl, inner](const GraspPlan& g) {
    if (inner.grasp_planned) inner.grasp_planned(g);
    std::lock_guard lock(impl->mutex);
    impl->grasp = g;
    ++impl->handed;
    impl->changed.notify_one();
  };
  return o;
}

void UiBridge::Line(const std::string& line) {
  std::lock_guard lock(impl_->mutex);
  impl_->log.push_back(line);
  if (impl_->log.size() > 300) impl_->log.erase(impl_->log.begin());
  impl_->log_dirty = true;
  ++impl_->handed;
  impl_->changed.notify_one();
}

void UiBridge::Finished(const ClearReport& r, const nlohmann::json& report) {
  std::lock_guard lock(impl_->mutex);
  for (; impl_->log_seen < r.log.size(); ++impl_->log_seen)
    impl_->log.push_back(r.log[impl_->log_seen]);
  impl_->log_dirty = true;
  impl_->finished = true;
  impl_->cleared = r.cleared;
  impl_->stop_reason = r.stop_reason;
  impl_->state = r.cleared ? "Cleared" : "Stopped";
  impl_->total_s = r.total_s;
  impl_->state_dirty = true;
  impl_->report = nlohmann::json{{"report", report},
                                 {"pictures", report.value("pictures", nlohmann::json::array())}};
  ++impl_->handed;
  impl_->changed.notify_one();
}

void UiBridge::Flush(std::chrono::milliseconds timeout) {
  std::unique_lock lock(impl_->mutex);
  const std::uint64_t want = impl_->handed;
  impl_->changed.notify_one();
  impl_->flushed.wait_for(lock, timeout, [&] { return impl_->published >= want; });
}

void UiBridge::Idle(const nlohmann::json& idle) {
  std::lock_guard lock(impl_->mutex);
  impl_->idle = idle;
  ++impl_->handed;
  impl_->changed.notify_one();
}

}  // namespace binpick::control::internal

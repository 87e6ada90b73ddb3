#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <utility>

#include <arv.h>
#include <spdlog/spdlog.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/gige_camera.hpp>

namespace binpick::hw {

namespace {

// Takes a GError's message and frees it.
std::string Take(GError*& error) {
  std::string text = error && error->message ? error->message : "unknown error";
  g_clear_error(&error);
  return text;
}

std::string Str(const char* s) { return s ? s : ""; }

std::string Number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

}  // namespace

std::vector<GigEDeviceInfo> DiscoverGigEDevices() {
  arv_update_device_list();
  std::vector<GigEDeviceInfo> out;
  const unsigned n = arv_get_n_devices();
  for (unsigned i = 0; i < n; ++i) {
    out.push_back({Str(arv_get_device_id(i)), Str(arv_get_device_vendor(i)),
                   Str(arv_get_device_model(i)), Str(arv_get_device_serial_nbr(i)),
                   Str(arv_get_device_address(i)), Str(arv_get_device_protocol(i))});
  }
  return out;
}

struct GigECamera::Impl {
  std::string name;
  CameraConfig config;
  std::shared_ptr<const Clock> clock;
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  gulong lost_handler = 0;
  std::atomic<bool> control_lost{false};
  CameraInfo info;
  GigECameraStats stats;
  // The stream counters of streams already released (a reopen starts a new stream).
  GigECameraStats released;

  std::string Where() const {
    return config.basler.address.empty() ? "serial " + config.basler.serial : config.basler.address;
  }

  static void OnControlLost(ArvDevice*, gpointer self) {
    static_cast<Impl*>(self)->control_lost = true;  // Aravis's heartbeat thread: only a flag
  }

  // The Aravis name to open: the address, or the id of the device with the configured serial.
  std::string Locate() const {
    if (!config.basler.address.empty()) return config.basler.address;
    std::string seen;
    for (const GigEDeviceInfo& d : DiscoverGigEDevices()) {
      if (d.serial == config.basler.serial) return d.id;
      seen += (seen.empty() ? "" : ", ") + d.id + " at " + d.address;
    }
    throw DeviceError(name + ": no camera with serial " + config.basler.serial +
                      " answered discovery (seen: " + (seen.empty() ? "none" : seen) + ")");
  }

  // One open of the camera (Open's worker and the caller share it).
  struct Attempt {
    std::mutex mutex;
    std::condition_variable finished;
    bool done = false;
    bool abandoned = false;
    // What failed, as text: the exception itself stays on the worker's thread (handing one
    // object between threads leaves its last release to whichever thread is last).
    enum class Failure { kNone, kDevice, kTimeout, kOther } failure = Failure::kNone;
    std::string error;
  };
  // An open abandoned after its limit whose thread still runs (it finishes on its own): a new
  // open waits for it, no longer than its own limit, rather than run beside it in Aravis.
  std::shared_ptr<Attempt> pending;

  // Opens the camera on a worker thread and waits for it at most `limit` (the longer of
  // camera.basler.timeout_ms and 1 s): a camera that answers discovery but not its register
  // reads would otherwise hold the caller for Aravis's GVCP timeouts and retries, one read after
  // another. A worker still opening after the limit is left to finish on its own objects, which
  // it then lets go of; this camera stays closed.
  void Open() {
    const auto limit =
        std::max<std::chrono::milliseconds>(config.basler.timeout, std::chrono::milliseconds(1000));
    if (pending) {
      std::unique_lock lock(pending->mutex);
      if (!pending->finished.wait_for(lock, limit, [&] { return pending->done; })) {
        throw TimeoutError(name + ": an earlier open of the camera at " + Where() +
                           " is still waiting on it; not opening it again beside that one");
      }
      lock.unlock();
      pending.reset();
    }
    auto attempt = std::make_shared<Attempt>();
    auto worker = std::make_shared<Impl>();
    worker->name = name;
    worker->config = config;
    worker->clock = clock;
    std::thread([attempt, worker] {
      Attempt::Failure failure = Attempt::Failure::kNone;
      std::string error;
      try {
        worker->OpenHere();
      } catch (const TimeoutError& e) {
        failure = Attempt::Failure::kTimeout;
        error = e.what();
      } catch (const DeviceError& e) {
        failure = Attempt::Failure::kDevice;
        error = e.what();
      } catch (const std::exception& e) {
        failure = Attempt::Failure::kOther;
        error = e.what();
      }
      std::lock_guard lock(attempt->mutex);
      attempt->done = true;
      attempt->failure = failure;
      attempt->error = std::move(error);
      if (attempt->abandoned) worker->Release();  // nobody takes it any more
      attempt->finished.notify_all();
    }).detach();
    std::unique_lock lock(attempt->mutex);
    if (!attempt->finished.wait_for(lock, limit, [&] { return attempt->done; })) {
      attempt->abandoned = true;
      pending = attempt;
      throw TimeoutError(name + ": the camera at " + Where() + " did not finish opening within " +
                         std::to_string(limit.count()) +
                         " ms (camera.basler.timeout_ms): it answers discovery but not, or too "
                         "slowly, its register reads");
    }
    switch (attempt->failure) {
      case Attempt::Failure::kNone:
        break;
      case Attempt::Failure::kTimeout:
        throw TimeoutError(attempt->error);
      case Attempt::Failure::kDevice:
        throw DeviceError(attempt->error);
      case Attempt::Failure::kOther:
        throw Error(attempt->error);
    }
    camera = std::exchange(worker->camera, nullptr);
    stream = std::exchange(worker->stream, nullptr);
    info = worker->info;
    control_lost = false;
    lost_handler = g_signal_connect(arv_camera_get_device(camera), "control-lost",
                                    G_CALLBACK(&Impl::OnControlLost), this);
  }

  // Open's work, on the calling thread; the control-lost handler is connected by Open.
  void OpenHere() {
    const std::string target = Locate();
    GError* error = nullptr;
    camera = arv_camera_new(target.c_str(), &error);
    if (!camera) {
      throw DeviceError(name + ": cannot open the camera at " + Where() + ": " + Take(error));
    }
    try {
      info.model = Str(arv_camera_get_vendor_name(camera, nullptr)) + " " +
                   Str(arv_camera_get_model_name(camera, nullptr));
      info.serial = Str(arv_camera_get_device_serial_number(camera, nullptr));
      if (!config.basler.serial.empty() && info.serial != config.basler.serial) {
        throw DeviceError(name + ": the camera at " + Where() + " has serial " + info.serial +
                          ", camera.basler.serial is " + config.basler.serial);
      }
      Apply();
      CreateStream();
    } catch (...) {
      Release();
      throw;
    }
  }

  void Check(GError*& error, const std::string& what) const {
    if (error) throw DeviceError(name + ": " + what + ": " + Take(error));
  }

  void ApplyExposure() {
    GError* error = nullptr;
    double lo = 0, hi = 0;
    arv_camera_get_exposure_time_bounds(camera, &lo, &hi, &error);
    Check(error, "reading the exposure range");
    const double us = static_cast<double>(config.exposure.count());
    if (us < lo || us > hi) {
      throw DeviceError(name + ": camera.exposure_us " + Number(us) + " is outside the camera's " +
                        Number(lo) + " to " + Number(hi) + " us");
    }
    arv_camera_set_exposure_time(camera, us, &error);  // ExposureTime or ExposureTimeAbs
    Check(error, "setting the exposure to " + Number(us) + " us");
  }

  void ApplyGain() {
    GError* error = nullptr;
    if (arv_camera_is_feature_available(camera, "Gain", nullptr)) {
      double lo = 0, hi = 0;
      arv_camera_get_float_bounds(camera, "Gain", &lo, &hi, &error);
      Check(error, "reading the gain range");
      if (config.gain_db < lo || config.gain_db > hi) {
        throw DeviceError(name + ": camera.gain_db " + Number(config.gain_db) +
                          " is outside the camera's " + Number(lo) + " to " + Number(hi) + " dB");
      }
      arv_camera_set_float(camera, "Gain", config.gain_db, &error);
      Check(error, "setting the gain");
      return;
    }
    // Older GigE models have only GainRaw, in device units: only "no gain" maps without a
    // per-model table.
    if (arv_camera_is_feature_available(camera, "GainRaw", nullptr)) {
      if (config.gain_db != 0.0) {
        throw DeviceError(name + ": this camera has only GainRaw (device units, not dB); set " +
                          "camera.gain_db to 0 or tune GainRaw in the vendor's tool");
      }
      gint64 lo = 0, hi = 0;
      arv_camera_get_integer_bounds(camera, "GainRaw", &lo, &hi, &error);
      Check(error, "reading the GainRaw range");
      arv_camera_set_integer(camera, "GainRaw", lo, &error);
      Check(error, "setting GainRaw");
      return;
    }
    if (config.gain_db != 0.0) {
      throw DeviceError(name + ": the camera has no gain feature; camera.gain_db must be 0");
    }
  }

  void Apply() {
    GError* error = nullptr;
    guint n = 0;
    const char** formats = arv_camera_dup_available_pixel_formats_as_strings(camera, &n, &error);
    Check(error, "reading the pixel formats");
    bool mono8 = false;
    std::string list;
    for (guint i = 0; i < n; ++i) {
      mono8 = mono8 || std::strcmp(formats[i], "Mono8") == 0;
      list += (list.empty() ? "" : ", ") + Str(formats[i]);
    }
    g_free(formats);
    if (!mono8) {
      throw DeviceError(name + ": the camera has no Mono8 pixel format (it has " + list +
                        "); binpick needs a mono camera");
    }
    arv_camera_set_pixel_format(camera, ARV_PIXEL_FORMAT_MONO_8, &error);
    Check(error, "setting Mono8");
    ApplyExposure();
    ApplyGain();

    const std::string source = config.trigger == TriggerMode::kSoftware
                                   ? std::string("Software")
                                   : config.basler.line_trigger_source;
    const char** sources = arv_camera_dup_available_trigger_sources(camera, &n, &error);
    Check(error, "reading the trigger sources");
    bool has = false;
    list.clear();
    for (guint i = 0; i < n; ++i) {
      has = has || source == sources[i];
      list += (list.empty() ? "" : ", ") + Str(sources[i]);
    }
    g_free(sources);
    if (!has) {
      throw DeviceError(name + ": the camera has no trigger source " + source + " (it has " + list +
                        "); see camera.trigger and camera.basler.line_trigger_source");
    }
    arv_camera_set_trigger(camera, source.c_str(), &error);
    Check(error, "setting the trigger to " + source);
    arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
    Check(error, "setting continuous acquisition");

    if (arv_camera_is_gv_device(camera)) {
      arv_camera_gv_set_packet_size(camera, config.basler.packet_size_bytes, &error);
      Check(error, "setting GevSCPSPacketSize to " +
                       std::to_string(config.basler.packet_size_bytes) +
                       " bytes (jumbo frames need the link's MTU raised too)");
      if (arv_camera_is_feature_available(camera, "GevSCPD", nullptr)) {
        arv_camera_set_integer(camera, "GevSCPD", config.basler.inter_packet_delay_ticks, &error);
        Check(error, "setting GevSCPD");
      } else if (config.basler.inter_packet_delay_ticks != 0) {
        throw DeviceError(name + ": the camera has no GevSCPD; " +
                          "camera.basler.inter_packet_delay_ticks must be 0");
      }
    }
    gint x = 0, y = 0;
    arv_camera_get_region(camera, &x, &y, &info.width, &info.height, &error);
    Check(error, "reading the image size");
  }

  void CreateStream() {
    GError* error = nullptr;
    stream = arv_camera_create_stream(camera, nullptr, nullptr, &error);
    if (!stream) throw DeviceError(name + ": cannot create the stream: " + Take(error));
    const guint payload = arv_camera_get_payload(camera, &error);
    Check(error, "reading the payload size");
    for (int i = 0; i < config.basler.buffers; ++i)
      arv_stream_push_buffer(stream, arv_buffer_new(payload, nullptr));
  }

  std::uint64_t StreamInfo(const char* key) const {
    return stream ? arv_stream_get_info_uint64_by_name(stream, key) : 0;
  }

  GigECameraStats Current() const {
    GigECameraStats s = stats;
    s.stream_completed = released.stream_completed + StreamInfo("n_completed_buffers");
    s.stream_failures = released.stream_failures + StreamInfo("n_failures");
    s.stream_underruns = released.stream_underruns + StreamInfo("n_underruns");
    s.missing_packets = released.missing_packets + StreamInfo("n_missing_packets");
    s.resent_packets = released.resent_packets + StreamInfo("n_resent_packets");
    return s;
  }

  // Lets go of camera and stream. When the camera is gone Aravis waits for its GVCP timeouts
  // (a few seconds).
  void Release() {
    const GigECameraStats s = Current();
    released.stream_completed = s.stream_completed;
    released.stream_failures = s.stream_failures;
    released.stream_underruns = s.stream_underruns;
    released.missing_packets = s.missing_packets;
    released.resent_packets = s.resent_packets;
    if (camera && lost_handler)
      g_signal_handler_disconnect(arv_camera_get_device(camera), lost_handler);
    lost_handler = 0;
    if (stream) g_object_unref(stream);
    stream = nullptr;
    if (camera) g_object_unref(camera);
    camera = nullptr;
  }

  void Start() {
    GError* error = nullptr;
    arv_camera_start_acquisition(camera, &error);
    Check(error, "starting acquisition");
  }

  void Stop() {
    if (!camera) return;
    GError* error = nullptr;
    arv_camera_stop_acquisition(camera, &error);
    if (error) spdlog::warn("{}: stopping acquisition: {}", name, Take(error));
  }

  void Reopen(bool active) {
    spdlog::warn("{}: the camera at {} dropped control or stopped answering; reopening it", name,
                 Where());
    Release();
    try {
      Open();
      if (active) Start();
    } catch (const DeviceError& e) {
      Release();
      control_lost = true;  // try again at the next grab
      throw DeviceError(name + ": lost, and not back yet: " + e.what());
    }
    ++stats.reopens;
    spdlog::warn("{}: reopened ({} so far); {}", name, stats.reopens, Line(Current()));
  }

  // Does the camera still answer a register read?
  std::string Probe() const {
    GError* error = nullptr;
    arv_camera_get_integer(camera, "Width", &error);
    return error ? Take(error) : std::string();
  }

  static std::string Line(const GigECameraStats& s) {
    char text[300];
    std::snprintf(text, sizeof text,
                  "stream: %llu frames completed, %llu failures, %llu underruns, %llu packets "
                  "missing, %llu resent; grabs: %llu frames, %llu incomplete, %llu timeouts, %llu "
                  "reopens",
                  static_cast<unsigned long long>(s.stream_completed),
                  static_cast<unsigned long long>(s.stream_failures),
                  static_cast<unsigned long long>(s.stream_underruns),
                  static_cast<unsigned long long>(s.missing_packets),
                  static_cast<unsigned long long>(s.resent_packets),
                  static_cast<unsigned long long>(s.frames),
                  static_cast<unsigned long long>(s.incomplete_frames),
                  static_cast<unsigned long long>(s.timeouts),
                  static_cast<unsigned long long>(s.reopens));
    return text;
  }
};

GigECamera::GigECamera(std::string name, CameraConfig config, std::shared_ptr<const Clock> clock)
    : Camera(name), impl_(std::make_unique<Impl>()) {
  impl_->name = std::move(name);
  impl_->config = std::move(config);
  impl_->clock = std::move(clock);
}

GigECamera::~GigECamera() { ShutdownNoThrow(); }

void GigECamera::OnConfigure() {
  if (impl_->config.basler.address.empty() && impl_->config.basler.serial.empty()) {
    throw DeviceError(Name() + ": camera.basler.address or camera.basler.serial must be set");
  }
  impl_->Open();
  spdlog::info("{}: {} serial {} ({}), {}x{} Mono8", Name(), impl_->info.model, impl_->info.serial,
               impl_->Where(), impl_->info.width, impl_->info.height);
}

void GigECamera::OnActivate() {
  if (!impl_->camera) impl_->Reopen(false);
  impl_->Start();
}

void GigECamera::OnDeactivate() { impl_->Stop(); }

void GigECamera::OnCleanup() {
  spdlog::info("{}: closing; {}", Name(), StatsLine());
  impl_->Release();
}

Image GigECamera::Grab(std::chrono::milliseconds timeout) {
  RequireActive("Grab");
  Impl& m = *impl_;
  if (m.control_lost || !m.camera) m.Reopen(true);
  const auto deadline = std::chrono::steady_clock::now() + timeout;

  // Frames that came before this call are not the one asked for.
  while (ArvBuffer* stale = arv_stream_try_pop_buffer(m.stream))
    arv_stream_push_buffer(m.stream, stale);

  const bool software = m.config.trigger == TriggerMode::kSoftware;
  for (int attempt = 0; attempt <= m.config.basler.frame_retries; ++attempt) {
    const Timestamp triggered = m.clock->Now();
    if (software) {
      GError* error = nullptr;
      arv_camera_software_trigger(m.camera, &error);
      if (error) {
        m.control_lost = true;
        ++m.stats.timeouts;
        throw TimeoutError(Name() + ": the camera at " + m.Where() +
                           " does not answer the software trigger (" + Take(error) +
                           "); it will be reopened at the next grab");
      }
    }
    // The next buffer with a frame in it. A buffer Aravis gives back cleared (as after the
    // stream started) holds no frame of this trigger and says nothing of the link: wait on.
    ArvBuffer* buffer = nullptr;
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::microseconds>(
          deadline - std::chrono::steady_clock::now());
      buffer = left.count() > 0
                   ? arv_stream_timeout_pop_buffer(m.stream, static_cast<guint64>(left.count()))
                   : nullptr;
      if (!buffer) break;
      const ArvBufferStatus status = arv_buffer_get_status(buffer);
      if (status != ARV_BUFFER_STATUS_CLEARED && status != ARV_BUFFER_STATUS_FILLING) break;
      arv_stream_push_buffer(m.stream, buffer);
      buffer = nullptr;
    }
    if (!buffer) {
      ++m.stats.timeouts;
      // Aravis's heartbeat may already have said so; a register read costs its GVCP timeouts.
      const std::string silent = m.control_lost ? "control lost" : m.Probe();
      if (!silent.empty()) {
        m.control_lost = true;
        throw TimeoutError(Name() + ": no frame within " + std::to_string(timeout.count()) +
                           " ms, and the camera at " + m.Where() + " does not answer (" + silent +
                           "); it will be reopened at the next grab");
      }
      throw TimeoutError(Name() + ": no complete frame within " + std::to_string(timeout.count()) +
                         " ms (trigger " +
                         (software ? "software" : m.config.basler.line_trigger_source) +
                         "); the camera answers. " + Impl::Line(m.Current()));
    }
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      ++m.stats.incomplete_frames;
      spdlog::warn("{}: frame {} incomplete (Aravis buffer status {}), attempt {} of {}; {}",
                   Name(), arv_buffer_get_frame_id(buffer), static_cast<int>(status), attempt + 1,
                   m.config.basler.frame_retries + 1, Impl::Line(m.Current()));
      arv_stream_push_buffer(m.stream, buffer);
      continue;
    }
    Image image;
    image.width = arv_buffer_get_image_width(buffer);
    image.height = arv_buffer_get_image_height(buffer);
    image.frame_id = arv_buffer_get_frame_id(buffer);
    std::size_t size = 0;
    const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(buffer, &size));
    const std::size_t expected = static_cast<std::size_t>(image.width) * image.height;
    const ArvPixelFormat format = arv_buffer_get_image_pixel_format(buffer);
    if (format != ARV_PIXEL_FORMAT_MONO_8 || size < expected) {
      arv_stream_push_buffer(m.stream, buffer);
      throw DeviceError(Name() + ": frame " + std::to_string(image.frame_id) +
                        " is not a Mono8 image of " + std::to_string(image.width) + "x" +
                        std::to_string(image.height) + " (" + std::to_string(size) + " bytes)");
    }
    image.pixels.assign(data, data + expected);
    if (software) {
      // The exposure starts when the trigger arrives: its middle is half an exposure later
      // (the trigger's own latency, well under a millisecond on a direct link, is not counted).
      image.stamp = triggered + m.config.exposure / 2;
    } else {
      // Aravis stamps the frame's arrival on the host's real-time clock; the exposure ended
      // before the readout that arrived.
      const auto real_now = std::chrono::duration_cast<Timestamp>(
          std::chrono::system_clock::now().time_since_epoch());
      const Timestamp age =
          real_now - Timestamp(static_cast<std::int64_t>(arv_buffer_get_system_timestamp(buffer)));
      image.stamp = m.clock->Now() - age - m.config.exposure / 2;
    }
    arv_stream_push_buffer(m.stream, buffer);
    ++m.stats.frames;
    return image;
  }
  throw DeviceError(Name() + ": " + std::to_string(m.config.basler.frame_retries + 1) +
                    " frames in a row had missing packets; check the link (jumbo frames need "
                    "camera.basler.packet_size_bytes and the MTU to agree; several cameras on "
                    "one link need camera.basler.inter_packet_delay_ticks). " +
                    Impl::Line(m.Current()));
}

namespace {

// Sets a configured value and applies it to the open camera; a refusal restores the old value.
template <class T>
void SetAndApply(const Device& device, const char* operation, T& field, T value,
                 const std::function<void()>& apply) {
  if (device.State() == LifecycleState::kUnconfigured) {
    throw LifecycleError(device.Name() + ": " + operation + " needs the camera configured");
  }
  const T before = field;
  field = value;
  try {
    apply();
  } catch (...) {
    field = before;
    throw;
  }
}

}  // namespace

void GigECamera::SetExposure(std::chrono::microseconds exposure) {
  SetAndApply(*this, "SetExposure", impl_->config.exposure, exposure, [this] {
    if (impl_->camera) impl_->ApplyExposure();
  });
}

void GigECamera::SetGain(double gain_db) {
  SetAndApply(*this, "SetGain", impl_->config.gain_db, gain_db, [this] {
    if (impl_->camera) impl_->ApplyGain();
  });
}

CameraInfo GigECamera::Info() const {
  if (State() == LifecycleState::kUnconfigured) {
    throw LifecycleError(Name() + ": Info needs the camera configured");
  }
  return impl_->info;
}

GigECameraStats GigECamera::Stats() const { return impl_->Current(); }

std::string GigECamera::StatsLine() const { return Impl::Line(impl_->Current()); }

}  // namespace binpick::hw

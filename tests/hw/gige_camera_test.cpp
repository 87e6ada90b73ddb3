// The GigE Vision camera driver against Aravis's own fake GigE Vision camera, in this process on
// 127.0.0.1 (UDP 3956: one fake at a time, so these tests hold a ctest resource lock).
//
// The fake fills Mono8 frames with a diagonal ramp: pixel (x, y) of frame f is
// ((x + y + f) mod 255) * (1 + gain + log10(exposure_us / 10000)), clipped to 0..255
// (Aravis 0.8.26, arvfakecamera.c).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include <arpa/inet.h>
#include <arv.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/gige_camera.hpp>

namespace binpick::hw {
namespace {

constexpr const char* kSerial = "BPTEST01";

class FakeCamera {
 public:
  FakeCamera() : fake_(arv_gv_fake_camera_new("127.0.0.1", kSerial)) {}
  ~FakeCamera() { Stop(); }
  void Stop() {
    if (fake_) g_object_unref(fake_);
    fake_ = nullptr;
  }
  void Start() {
    if (!fake_) fake_ = arv_gv_fake_camera_new("127.0.0.1", kSerial);
  }
  void SetLostRatio(double ratio) { g_object_set(fake_, "gvsp-lost-ratio", ratio, nullptr); }
  bool Running() const { return fake_ && arv_gv_fake_camera_is_running(fake_); }
  std::uint32_t Register(std::uint32_t address) const {
    guint32 v = 0;
    arv_fake_camera_read_register(arv_gv_fake_camera_get_fake_camera(fake_), address, &v);
    return v;
  }

 private:
  ArvGvFakeCamera* fake_;
};

// Pixels that differ from the fake's pattern for frame `frame_id`.
int Mismatches(const Image& image, double scale) {
  int bad = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const double v =
          static_cast<double>((static_cast<std::uint64_t>(x + y) + image.frame_id) % 255) * scale;
      const int expected = static_cast<int>(std::clamp(v, 0.0, 255.0));
      bad += image.At(x, y) != expected;
    }
  }
  return bad;
}

struct GigECameraTest : ::testing::Test {
  FakeCamera fake;
  CameraConfig config = [] {
    CameraConfig c;
    c.backend = CameraBackend::kBasler;
    c.basler.address = "127.0.0.1";
    c.basler.timeout = std::chrono::milliseconds(2000);
    return c;
  }();
  std::shared_ptr<SteadyClock> clock = std::make_shared<SteadyClock>();

  void SetUp() override { ASSERT_TRUE(fake.Running()) << "UDP 3956 on 127.0.0.1 is taken"; }
  std::unique_ptr<GigECamera> Make() {
    return std::make_unique<GigECamera>("camera", config, clock);
  }
};

TEST_F(GigECameraTest, DiscoveryFindsTheFakeWithItsSerialAndAddress) {
  const std::vector<GigEDeviceInfo> found = DiscoverGigEDevices();
  const auto it = std::find_if(found.begin(), found.end(),
                               [](const GigEDeviceInfo& d) { return d.serial == kSerial; });
  ASSERT_NE(it, found.end()) << found.size() << " devices found, none with serial " << kSerial;
  EXPECT_EQ(it->address, "127.0.0.1");
  EXPECT_EQ(it->vendor, "Aravis");
  EXPECT_EQ(it->model, "Fake");
  EXPECT_EQ(it->protocol, "GigEVision");
}

TEST_F(GigECameraTest, ConfiguresTheDeviceAndGrabsFramesOfTheFakesPatternBySoftwareTrigger) {
  config.basler.packet_size_bytes = 1500;
  config.basler.inter_packet_delay_ticks = 250;
  auto camera = Make();
  camera->Configure();
  const CameraInfo info = camera->Info();
  EXPECT_EQ(info.model, "Aravis Fake");
  EXPECT_EQ(info.serial, kSerial);
  EXPECT_EQ(info.width, 512);
  EXPECT_EQ(info.height, 512);
  // The packet size reached the device's stream channel register (GevSCPSPacketSize), and the
  // inter-packet delay its GevSCPD register.
  EXPECT_EQ(fake.Register(0x0d04) & 0xffffu, 1500u);
  EXPECT_EQ(fake.Register(0x0d08), 250u);
  camera->Activate();
  std::uint64_t last_id = 0;
  for (int k = 0; k < 3; ++k) {
    const Timestamp before = clock->Now();
    const Image image = camera->Grab(std::chrono::milliseconds(2000));
    ASSERT_EQ(image.width, 512);
    ASSERT_EQ(image.height, 512);
    EXPECT_EQ(Mismatches(image, 1.0), 0) << "frame " << image.frame_id;
    if (k > 0) {
      EXPECT_GT(image.frame_id, last_id);
    }
    last_id = image.frame_id;
    // On the cell clock (not the camera's tick counter): half an exposure (10 ms) after the
    // trigger, which was sent between `before` and now.
    EXPECT_GE(image.stamp, before + std::chrono::milliseconds(5));
    EXPECT_LE(image.stamp, clock->Now() + std::chrono::milliseconds(5));
  }
  const GigECameraStats stats = camera->Stats();
  EXPECT_EQ(stats.frames, 3u);
  EXPECT_EQ(stats.incomplete_frames, 0u);
  EXPECT_GE(stats.stream_completed, 3u);
  EXPECT_EQ(stats.missing_packets, 0u);
  camera->Deactivate();
  camera->Cleanup();
}

TEST_F(GigECameraTest, ExposureReachesTheCameraAndOutOfRangeValuesNameTheRange) {
  config.exposure = std::chrono::microseconds(100000);  // the fake's scale: 1 + log10(10) = 2
  auto camera = Make();
  camera->Configure();
  camera->Activate();
  EXPECT_EQ(Mismatches(camera->Grab(std::chrono::milliseconds(2000)), 2.0), 0);
  camera->SetExposure(std::chrono::microseconds(10000));
  EXPECT_EQ(Mismatches(camera->Grab(std::chrono::milliseconds(2000)), 1.0), 0);
  try {
    camera->SetExposure(std::chrono::microseconds(5));
    FAIL() << "5 us accepted";
  } catch (const DeviceError& e) {
    EXPECT_STREQ(e.what(), "camera: camera.exposure_us 5 is outside the camera's 10 to 1e+07 us");
  }
  // The fake has only GainRaw: a gain in dB cannot be mapped onto it.
  EXPECT_THROW(camera->SetGain(6.0), DeviceError);
  EXPECT_EQ(Mismatches(camera->Grab(std::chrono::milliseconds(2000)), 1.0), 0);
}

TEST_F(GigECameraTest, AWrongSerialOrATriggerSourceTheCameraLacksIsRefused) {
  config.basler.serial = "OTHER";
  try {
    Make()->Configure();
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_STREQ(e.what(),
                 "camera: the camera at 127.0.0.1 has serial BPTEST01, "
                 "camera.basler.serial is OTHER");
  }
  config.basler.serial.clear();
  config.trigger = TriggerMode::kLine;
  config.basler.line_trigger_source = "Line1";
  try {
    Make()->Configure();
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_STREQ(e.what(),
                 "camera: the camera has no trigger source Line1 (it has Line0, "
                 "Software); see camera.trigger and camera.basler.line_trigger_source");
  }
}

TEST_F(GigECameraTest, OpensBySerialAloneThroughDiscovery) {
  config.basler.address.clear();
  config.basler.serial = kSerial;
  auto camera = Make();
  camera->Configure();
  EXPECT_EQ(camera->Info().serial, kSerial);
  config.basler.serial = "NOSUCH";
  try {
    Make()->Configure();
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("no camera with serial NOSUCH answered discovery"),
              std::string::npos)
        << e.what();
  }
}

TEST_F(GigECameraTest, WithoutLinePulsesAGrabTimesOutAndSaysTheCameraStillAnswers) {
  // Nothing pulses the fake's Line0: the camera is there but sends no frame.
  config.trigger = TriggerMode::kLine;
  config.basler.line_trigger_source = "Line0";
  auto camera = Make();
  camera->Configure();
  camera->Activate();
  const auto t0 = std::chrono::steady_clock::now();
  try {
    camera->Grab(std::chrono::milliseconds(300));
    FAIL() << "a frame without a trigger";
  } catch (const TimeoutError& e) {
    EXPECT_NE(std::string(e.what()).find("no complete frame within 300 ms (trigger Line0); the "
                                         "camera answers"),
              std::string::npos)
        << e.what();
  }
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  EXPECT_EQ(camera->Stats().timeouts, 1u);
  EXPECT_EQ(camera->Stats().reopens, 0u);
}

TEST_F(GigECameraTest, FramesWithMissingPacketsAreReportedAndRetried) {
  auto camera = Make();
  camera->Configure();
  camera->Activate();
  // The fake drops a fifth of its stream packets: none of a frame's ~180 packets survives all.
  fake.SetLostRatio(0.2);
  try {
    camera->Grab(std::chrono::milliseconds(2000));
    FAIL() << "a frame with missing packets was returned";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("3 frames in a row had missing packets"),
              std::string::npos)
        << e.what();
  }
  GigECameraStats stats = camera->Stats();
  EXPECT_EQ(stats.incomplete_frames, 3u);  // the first try and frame_retries = 2 more
  EXPECT_GT(stats.missing_packets, 0u);
  // The link heals: the next grab is whole, and the buffers all came back to the pool: six
  // grabs from a pool of four bring no new underrun. (A slow process - a sanitizer build - may
  // see underruns before, while the fake streams faster than it takes; they are not counted.)
  const std::uint64_t underruns_before = stats.stream_underruns;
  fake.SetLostRatio(0.0);
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(Mismatches(camera->Grab(std::chrono::milliseconds(2000)), 1.0), 0);
  }
  stats = camera->Stats();
  EXPECT_EQ(stats.frames, 6u);
  EXPECT_EQ(stats.stream_underruns, underruns_before);
}

TEST_F(GigECameraTest, ATimeoutWhenTheCameraStopsAndRecoveryWhenItComesBack) {
  auto camera = Make();
  camera->Configure();
  camera->Activate();
  ASSERT_EQ(Mismatches(camera->Grab(std::chrono::milliseconds(2000)), 1.0), 0);

  fake.Stop();
  auto t0 = std::chrono::steady_clock::now();
  try {
    camera->Grab(std::chrono::milliseconds(300));
    FAIL() << "a frame from a camera that is gone";
  } catch (const TimeoutError& e) {
    // The software trigger's write goes unanswered (or, had it gone out, the frame's wait would).
    EXPECT_NE(std::string(e.what()).find("does not answer"), std::string::npos) << e.what();
  }
  // The grab's 300 ms, and Aravis's GVCP timeouts for the unanswered trigger (about 2.5 s).
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(4));
  // Still gone: the reopen fails and says so, after releasing the lost camera and trying to
  // open it (GVCP timeouts again: about 10 s).
  t0 = std::chrono::steady_clock::now();
  try {
    camera->Grab(std::chrono::milliseconds(300));
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("lost, and not back yet"), std::string::npos) << e.what();
  }

  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(15));
  fake.Start();
  ASSERT_TRUE(fake.Running());
  const Image image = camera->Grab(std::chrono::milliseconds(2000));
  EXPECT_EQ(Mismatches(image, 1.0), 0);
  EXPECT_EQ(camera->Stats().reopens, 1u);
  EXPECT_GE(camera->Stats().timeouts, 1u);
  camera->Deactivate();
  camera->Cleanup();
}

// A GigE Vision device that answers discovery and then nothing: a camera that freezes while it
// is opened (a firmware hang, a switch that passes broadcasts but drops the control channel).
class FrozenCamera {
 public:
  explicit FrozenCamera(const char* address) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(3956);
    ::inet_pton(AF_INET, address, &a.sin_addr);
    bound_ = fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    ip_ = a.sin_addr.s_addr;
    if (bound_) thread_ = std::thread([this] { Serve(); });
  }
  ~FrozenCamera() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
    if (fd_ >= 0) ::close(fd_);
  }
  bool Bound() const { return bound_; }
  int Discoveries() const { return discoveries_; }
  int Ignored() const { return ignored_; }

 private:
  void Serve() {
    while (running_) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      unsigned char in[1500];
      sockaddr_in from{};
      socklen_t len = sizeof from;
      const ssize_t n = ::recvfrom(fd_, in, sizeof in, 0, reinterpret_cast<sockaddr*>(&from), &len);
      if (n < 8 || in[0] != 0x42) continue;
      const int command = in[2] << 8 | in[3];
      if (command != 0x0002) {  // anything but DISCOVERY_CMD: no answer, ever
        ++ignored_;
        continue;
      }
      ++discoveries_;
      // DISCOVERY_ACK: status 0, answer 0x0003, 248 bytes of the bootstrap registers.
      unsigned char out[8 + 248] = {};
      out[2] = 0x00;
      out[3] = 0x03;
      out[4] = 0x00;
      out[5] = 0xF8;
      out[6] = in[6];
      out[7] = in[7];
      unsigned char* r = out + 8;
      r[1] = 1;  // version 1.2
      r[3] = 2;
      r[4] = 0x80;  // big endian device
      const unsigned char mac[6] = {0x00, 0x30, 0x53, 0x01, 0x02, 0x03};
      std::memcpy(r + 0x0A, mac, 6);
      r[0x13] = 0x07;
      r[0x17] = 0x04;
      std::memcpy(r + 0x24, &ip_, 4);  // network order, as on the wire
      const std::uint32_t mask = htonl(0xFF000000u);
      std::memcpy(r + 0x34, &mask, 4);
      std::strcpy(reinterpret_cast<char*>(r + 0x48), "Basler");
      std::strcpy(reinterpret_cast<char*>(r + 0x68), "acA1300-30gm");
      std::strcpy(reinterpret_cast<char*>(r + 0x88), "frozen");
      std::strcpy(reinterpret_cast<char*>(r + 0xD8), "FROZEN01");
      ::sendto(fd_, out, sizeof out, 0, reinterpret_cast<sockaddr*>(&from), len);
    }
  }

  int fd_ = -1;
  bool bound_ = false;
  std::uint32_t ip_ = 0;
  std::atomic<bool> running_{true};
  std::atomic<int> discoveries_{0}, ignored_{0};
  std::thread thread_;
};

TEST(GigECameraOpen, ACameraThatFreezesWhileOpeningFailsWithinTheTimeout) {
  FrozenCamera frozen("127.0.0.2");
  ASSERT_TRUE(frozen.Bound()) << "UDP 3956 on 127.0.0.2 is taken";
  CameraConfig config;
  config.backend = CameraBackend::kBasler;
  config.basler.address = "127.0.0.2";
  config.basler.timeout = std::chrono::milliseconds(1500);
  GigECamera camera("camera", config, std::make_shared<SteadyClock>());
  const auto t0 = std::chrono::steady_clock::now();
  try {
    camera.Configure();
    FAIL() << "a camera that never answers a register read was opened";
  } catch (const TimeoutError& e) {
    EXPECT_NE(std::string(e.what()).find("did not finish opening within 1500 ms"),
              std::string::npos)
        << e.what();
  } catch (const DeviceError& e) {
    // Aravis gave up by itself first: allowed, as long as it was within the bound.
    SUCCEED() << e.what();
  }
  const double waited_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(waited_s, 1.5 + 0.5);  // the bound, and a little for the thread's start
  EXPECT_GE(frozen.Ignored(), 1);  // Aravis opens an address without discovery: reads, unanswered
  EXPECT_EQ(camera.State(), LifecycleState::kUnconfigured);
  // Tried again at once: it first waits for the abandoned open (never two beside each other in
  // Aravis), at most its bound, then opens anew within its bound; it fails either way, in time.
  const auto t1 = std::chrono::steady_clock::now();
  try {
    camera.Configure();
    FAIL() << "a camera that never answers a register read was opened";
  } catch (const TimeoutError& e) {
    const std::string what = e.what();
    EXPECT_TRUE(what.find("an earlier open of the camera at 127.0.0.2 is still") !=
                    std::string::npos ||
                what.find("did not finish opening within 1500 ms") != std::string::npos)
        << what;
  } catch (const DeviceError& e) {
    SUCCEED() << e.what();  // Aravis gave up by itself first
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count(),
            2 * 1.5 + 0.5);
}

}  // namespace
}  // namespace binpick::hw

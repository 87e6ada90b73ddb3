// The scanCONTROL transport over Micro-Epsilon's Linux SDK (libllt on libmescan, built on Aravis).
// The SDK is proprietary and installed by the site; this file is compiled only with
// -DBINPICK_WITH_SCANCONTROL_SDK=ON, and then against the SDK found on the system. Without it,
// MakeScanControlSdkTransport() gives a transport whose Connect() says how to get one.
#include <cctype>
#include <cstring>
#include <mutex>
#include <string>
#include <vector>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/scancontrol.hpp>

#if BINPICK_WITH_SCANCONTROL_SDK
#include <llt.h>
#endif

namespace binpick::hw {

#if BINPICK_WITH_SCANCONTROL_SDK

namespace {

class SdkTransport final : public ScanControlTransport {
 public:
  SdkTransport() : llt_(new CInterfaceLLT()) {}
  ~SdkTransport() override {
    Stop();
    Disconnect();
    delete llt_;
  }

  std::vector<std::string> Discover() override {
    char* interfaces[16] = {};
    const gint32 n = CInterfaceLLT::GetDeviceInterfaces(&interfaces[0], 16);
    std::vector<std::string> out;
    for (gint32 i = 0; i < n && i < 16; ++i) {
      if (interfaces[i]) out.emplace_back(interfaces[i]);
    }
    return out;
  }

  ScanControlIdentity Connect(const ScanControlConfig& config) override {
    const std::vector<std::string> found = Discover();
    if (found.empty()) throw DeviceError("scanCONTROL: no sensor found on the network");
    std::string chosen = found.front();
    if (!config.address.empty()) {
      chosen.clear();
      // The address as a whole word of the interface's name: 192.168.1.3 is not 192.168.1.30.
      const auto names = [&](const std::string& f) {
        for (std::size_t at = f.find(config.address); at != std::string::npos;
             at = f.find(config.address, at + 1)) {
          const std::size_t end = at + config.address.size();
          const auto part = [](char ch) {
            return std::isdigit(static_cast<unsigned char>(ch)) || ch == '.';
          };
          if ((at == 0 || !part(f[at - 1])) && (end == f.size() || !part(f[end]))) return true;
        }
        return false;
      };
      for (const std::string& f : found)
        if (chosen.empty() && names(f)) chosen = f;
      if (chosen.empty()) {
        std::string list;
        for (const std::string& f : found) list += (list.empty() ? "" : ", ") + f;
        throw DeviceError("scanCONTROL: no sensor at " + config.address + " (found: " + list + ")");
      }
    }
    Check(llt_->SetDeviceInterface(chosen.c_str()), "SetDeviceInterface " + chosen);
    Check(llt_->Connect(), "Connect to " + chosen);
    connected_ = true;
    try {
      return Identify(chosen);
    } catch (...) {
      Disconnect();  // the scanner stays unconfigured: nothing else would close it
      throw;
    }
  }

  ScanControlIdentity Identify(const std::string& chosen) {
    char name[128] = {};
    char vendor[128] = {};
    Check(llt_->GetDeviceName(name, sizeof name, vendor, sizeof vendor), "GetDeviceName");
    Check(llt_->RegisterControlLostCallback(
              reinterpret_cast<gpointer>(&SdkTransport::OnControlLost), this),
          "RegisterControlLostCallback");
    ScanControlIdentity id;
    id.model = name;
    id.address = chosen;
    // Assumed, to check at commissioning: the SDK's device name is the model, then "_" and the
    // serial. Without an "_" the whole name is the model and a configured serial will not match.
    const std::size_t underscore = id.model.rfind('_');
    if (underscore != std::string::npos) {
      id.serial = id.model.substr(underscore + 1);
      id.model.resize(underscore);
    }
    return id;
  }

  void Apply(const ScanControlSettings& s) override {
    Check(llt_->SetResolution(static_cast<guint32>(s.points_per_profile)), "SetResolution");
    Check(llt_->SetProfileConfig(PROFILE), "SetProfileConfig(PROFILE)");
    // Rate = 100000 / (shutter + idle), both in 10 us (REFERENCE.md).
    const long shutter = std::max(1L, static_cast<long>(s.exposure.count() / 10));
    const long period = static_cast<long>(100000.0 / s.profile_rate_hz + 0.5);
    if (period <= shutter) {
      throw DeviceError("scanCONTROL: exposure " + std::to_string(s.exposure.count()) +
                        " us does not fit a profile period at " +
                        std::to_string(s.profile_rate_hz) + " Hz");
    }
    Check(llt_->SetFeature(FEATURE_FUNCTION_SHUTTERTIME, static_cast<guint32>(shutter)),
          "SetFeature(SHUTTERTIME)");
    Check(llt_->SetFeature(FEATURE_FUNCTION_IDLETIME, static_cast<guint32>(period - shutter)),
          "SetFeature(IDLETIME)");
    Check(llt_->SetFeature(FEATURE_FUNCTION_TRIGGER, TRIG_INTERNAL), "SetFeature(TRIGGER)");
  }

  void Start(ProfileSink profile, LostSink lost) override {
    {
      std::lock_guard lock(mutex_);
      profile_ = std::move(profile);
      lost_ = std::move(lost);
    }
    Check(llt_->RegisterBufferCallback(reinterpret_cast<gpointer>(&SdkTransport::OnBuffer), this),
          "RegisterBufferCallback");
    Check(llt_->TransferProfiles(NORMAL_TRANSFER, true), "TransferProfiles(start)");
    streaming_ = true;
  }

  void Stop() override {
    if (!streaming_) return;
    streaming_ = false;
    llt_->TransferProfiles(NORMAL_TRANSFER, false);
    std::lock_guard lock(mutex_);
    profile_ = nullptr;
    lost_ = nullptr;
  }

  void Disconnect() override {
    if (!connected_) return;
    connected_ = false;
    llt_->Disconnect();
  }

 private:
  static void Check(gint32 ret, const std::string& what) {
    if (ret < GENERAL_FUNCTION_OK) {
      throw DeviceError("scanCONTROL SDK: " + what + " failed with error " + std::to_string(ret));
    }
  }
  static void OnBuffer(const void* data, size_t size, gpointer self) {
    auto* t = static_cast<SdkTransport*>(self);
    std::lock_guard lock(t->mutex_);
    if (t->profile_) t->profile_({static_cast<const std::uint8_t*>(data), size});
  }
  static void OnControlLost(gpointer self) {
    auto* t = static_cast<SdkTransport*>(self);
    std::lock_guard lock(t->mutex_);
    if (t->lost_) t->lost_("the SDK reported control lost (heartbeat)");
  }

  CInterfaceLLT* llt_;
  bool connected_ = false;
  bool streaming_ = false;
  std::mutex mutex_;
  ProfileSink profile_;
  LostSink lost_;
};

}  // namespace

std::unique_ptr<ScanControlTransport> MakeScanControlSdkTransport() {
  return std::make_unique<SdkTransport>();
}
bool ScanControlSdkAvailable() { return true; }

#else

namespace {

// Stands in for the SDK in builds without it: every use says how to build with one.
class MissingSdkTransport final : public ScanControlTransport {
 public:
  std::vector<std::string> Discover() override { return {}; }
  ScanControlIdentity Connect(const ScanControlConfig&) override { throw DeviceError(kWhy); }
  void Apply(const ScanControlSettings&) override { throw DeviceError(kWhy); }
  void Start(ProfileSink, LostSink) override { throw DeviceError(kWhy); }
  void Stop() override {}
  void Disconnect() override {}

 private:
  static constexpr const char* kWhy =
      "this binpick was built without the scanCONTROL SDK: install Micro-Epsilon's Linux SDK "
      "(libllt, libmescan) and configure with -DBINPICK_WITH_SCANCONTROL_SDK=ON";
};

}  // namespace

std::unique_ptr<ScanControlTransport> MakeScanControlSdkTransport() {
  return std::make_unique<MissingSdkTransport>();
}
bool ScanControlSdkAvailable() { return false; }

#endif

}  // namespace binpick::hw

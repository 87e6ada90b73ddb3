// Time on the cell clock.
#pragma once

#include <chrono>

namespace binpick::hw {

/// A point in time on the cell clock, as nanoseconds since the clock's epoch.
///
/// Every timestamp that crosses the hardware interfaces (images, laser profiles, robot poses) is
/// on this one clock so that they can be related: the real drivers map device clocks onto the
/// host's CLOCK_MONOTONIC (std::chrono::steady_clock), the twin uses its simulated time.
using Timestamp = std::chrono::nanoseconds;

/// Seconds as a double, for printing and arithmetic in SI.
inline double ToSeconds(Timestamp t) { return std::chrono::duration<double>(t).count(); }

/// A timestamp from seconds (rounded to the nearest nanosecond).
inline Timestamp FromSeconds(double s) {
  return std::chrono::round<Timestamp>(std::chrono::duration<double>(s));
}

/// The source of cell-clock timestamps. Implementations are thread-safe.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual Timestamp Now() const = 0;
};

/// The host's monotonic clock; what the real drivers stamp with.
class SteadyClock final : public Clock {
 public:
  Timestamp Now() const override {
    return std::chrono::duration_cast<Timestamp>(
        std::chrono::steady_clock::now().time_since_epoch());
  }
};

}  // namespace binpick::hw

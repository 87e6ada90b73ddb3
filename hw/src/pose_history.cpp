#include <algorithm>
#include <cstdio>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/pose_history.hpp>

namespace binpick::hw {

namespace {
std::string Seconds(Timestamp t) {
  char text[48];
  std::snprintf(text, sizeof text, "%.6f s", ToSeconds(t));
  return text;
}
}  // namespace

PoseHistory::PoseHistory(std::size_t capacity, Timestamp max_gap)
    : capacity_(capacity), max_gap_(max_gap) {
  if (max_gap_ <= Timestamp::zero()) {
    throw PoseHistoryError("pose history: max_gap must be positive, got " + Seconds(max_gap_));
  }
}

void PoseHistory::Append(Timestamp stamp, const Pose& pose) {
  if (!samples_.empty() && stamp <= samples_.back().stamp) {
    throw PoseHistoryError("pose history: sample at " + Seconds(stamp) +
                           " is not after the newest sample at " + Seconds(samples_.back().stamp) +
                           " (out of order or repeated)");
  }
  samples_.push_back({stamp, pose});
  if (capacity_ > 0 && samples_.size() > capacity_) samples_.pop_front();
}

Timestamp PoseHistory::Begin() const {
  if (samples_.empty()) throw PoseHistoryError("pose history: empty, it has no begin");
  return samples_.front().stamp;
}

Timestamp PoseHistory::End() const {
  if (samples_.empty()) throw PoseHistoryError("pose history: empty, it has no end");
  return samples_.back().stamp;
}

std::optional<Pose> PoseHistory::Lookup(Timestamp t, std::string* why) const {
  auto fail = [&](std::string reason) -> std::optional<Pose> {
    if (why) *why = std::move(reason);
    return std::nullopt;
  };
  if (samples_.empty()) return fail("pose requested at " + Seconds(t) + " from an empty history");
  if (t < samples_.front().stamp || t > samples_.back().stamp) {
    return fail("pose requested at " + Seconds(t) + ", outside the recorded span [" +
                Seconds(samples_.front().stamp) + ", " + Seconds(samples_.back().stamp) + "]");
  }
  // First sample with stamp >= t.
  const auto after = std::lower_bound(
      samples_.begin(), samples_.end(), t,
      [](const TimedPose& sample, Timestamp value) { return sample.stamp < value; });
  if (after->stamp == t) return after->pose;
  const auto before = std::prev(after);
  const Timestamp spacing = after->stamp - before->stamp;
  if (spacing > max_gap_) {
    return fail("pose requested at " + Seconds(t) + " falls in a gap of the pose stream from " +
                Seconds(before->stamp) + " to " + Seconds(after->stamp) + " (longer than " +
                Seconds(max_gap_) + ")");
  }
  const double s =
      static_cast<double>((t - before->stamp).count()) / static_cast<double>(spacing.count());
  return Interpolate(before->pose, after->pose, s);
}

Pose PoseHistory::At(Timestamp t) const {
  std::string why;
  if (auto pose = Lookup(t, &why)) return *pose;
  throw PoseHistoryError(why);
}

std::optional<Pose> PoseHistory::TryAt(Timestamp t) const { return Lookup(t, nullptr); }

PoseHistory PoseHistory::Between(Timestamp begin, Timestamp end) const {
  PoseHistory out(capacity_, max_gap_);
  for (const TimedPose& sample : samples_) {
    if (sample.stamp >= begin && sample.stamp <= end) out.samples_.push_back(sample);
  }
  return out;
}

}  // namespace binpick::hw

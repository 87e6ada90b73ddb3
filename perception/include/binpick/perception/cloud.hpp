// Laser profiles and robot poses to a point cloud in the robot's base frame, and the files a
// scan is kept in (raw profiles, the pose stream, PLY and PCD clouds).
//
// Each profile is stamped on the scanner's clock; the calibration's scanner_time_offset (profile
// clock minus pose clock) takes it to the pose clock, where the TCP pose is interpolated from
// the robot's 12 ms pose stream. A point (x, z) of the scanner frame is then
//   p_Base = X_BaseTcp(t) * X_FlangeTcp^-1 * X_FlangeScanner * (x, 0, z).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/pose_history.hpp>
#include <binpick/hw/profile_scanner.hpp>

namespace binpick::perception {

/// Points in the base frame, m, with the scanner's intensity and where each came from.
struct Cloud {
  std::vector<Eigen::Vector3f> points_m;
  std::vector<std::uint16_t> intensity;
  std::vector<std::uint32_t> profile;  // index of its profile in the input
  std::size_t Size() const { return points_m.size(); }
};

struct AssemblyStats {
  std::size_t profiles_used = 0;
  std::size_t profiles_without_pose = 0;  // stamped outside the pose stream (or in a gap)
  std::size_t profiles_outside_window = 0;
  std::size_t profiles_out_of_order = 0;  // stamped at or before the one before: left out
  std::size_t counter_gaps = 0;           // profiles the device's counter says were lost
  std::size_t profiles_dropout = 0;       // with a pose, but not one point reflected
  std::size_t points = 0;
};

/// Assembles the profiles whose pose-clock time lies in one of `windows` ([begin, end] pairs on
/// the pose clock; empty: all profiles). Profiles without a pose are counted, not guessed; so
/// are profiles out of order (left out) and gaps in the device's 24-bit counter.
Cloud AssembleCloud(const std::vector<hw::Profile>& profiles, const hw::PoseHistory& X_BaseTcp,
                    const hw::Calibration& calibration,
                    const std::vector<std::pair<hw::Timestamp, hw::Timestamp>>& windows = {},
                    AssemblyStats* stats = nullptr);

/// The cloud seen from straight above the boat, for pictures: the highest point per pixel as
/// height above the boat's floor (m; NaN where nothing was seen), rows from the boat's +y side
/// to its -y side, columns along its x; the interior plus `margin_m` all round.
struct PlanView {
  int width = 0;   // px
  int height = 0;  // px
  double pixel_m = 0.0;
  double x0_m = 0.0;  // boat-frame x of the left edge and y of the top edge
  double y0_m = 0.0;
  hw::Pose X_BoatBase = hw::Pose::Identity();
  std::vector<float> height_m;
  /// The pixel a base-frame point falls in; false outside the view.
  bool PixelOf(const Eigen::Vector3d& p_Base, int* u, int* v) const;
};
PlanView MakePlanView(const Cloud& cloud, const hw::BoatConfig& boat, double pixel_m,
                      double margin_m);

/// Binary PLY (little endian: float x y z in mm, ushort intensity), as CloudCompare and PCL read
/// it. Throws binpick::Error when the file cannot be written.
void WritePly(const Cloud& cloud, const std::filesystem::path& file);
/// Binary PCD v0.7 (x y z in mm as float, intensity as ushort).
void WritePcd(const Cloud& cloud, const std::filesystem::path& file);

/// Raw profiles, exactly as the scanner gave them, in one binary file (little endian):
///   "BPPROF01", u32 points per profile, u32 profile count; then per profile
///   i64 stamp (ns, scanner clock), u32 counter, and per point f32 x (m), f32 z (m, NaN: none),
///   u16 intensity.
void WriteProfiles(const std::vector<hw::Profile>& profiles, const std::filesystem::path& file);
/// A point is finite, or has z NaN (no reflection); a stamp is not negative; the file's size is the
/// header's to the byte.
inline constexpr std::uint32_t kMaxProfilePoints = 4096;
inline constexpr std::uintmax_t kMaxProfileFileBytes = std::uintmax_t{4} << 30;
/// Reads them back (a regular file only: a FIFO is refused, not waited on); throws
/// binpick::Error naming the file and the byte offset of what is wrong.
std::vector<hw::Profile> ReadProfiles(const std::filesystem::path& file);
/// The same from the file's bytes; `name` goes into the messages.
std::vector<hw::Profile> ParseProfiles(std::string_view bytes, const std::string& name);

/// The pose stream as CSV: stamp_ns, x_mm, y_mm, z_mm, a_deg, b_deg, c_deg (KUKA angles).
void WritePosesCsv(const hw::PoseHistory& poses, const std::filesystem::path& file);
inline constexpr std::uintmax_t kMaxPosesFileBytes = std::uintmax_t{1} << 30;
/// Reads it back (a regular file only); throws binpick::Error naming the file, line and what is
/// wrong there: every field a strict number (hw/numbers.hpp; positions within 10 m, angles within
/// 360 deg), stamps not negative and rising, at least one pose.
hw::PoseHistory ReadPosesCsv(const std::filesystem::path& file);
/// The same from the file's text; `name` goes into the messages.
hw::PoseHistory ParsePosesCsv(std::string_view text, const std::string& name);

}  // namespace binpick::perception

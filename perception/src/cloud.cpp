#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/numbers.hpp>
#include <binpick/hw/pose.hpp>
#include <binpick/perception/cloud.hpp>

namespace binpick::perception {

static_assert(std::endian::native == std::endian::little,
              "the scan files are little endian and written as the machine holds them");

namespace {

constexpr char kProfilesMagic[8] = {'B', 'P', 'P', 'R', 'O', 'F', '0', '1'};

// A file's bytes are made in memory and written whole (hw/files.hpp).
void Close(const std::ostringstream& out, const std::filesystem::path& file) {
  hw::WriteFileWhole(file, out.view());
}

template <typename T>
void Put(std::ostream& out, const T& value) {
  out.write(reinterpret_cast<const char*>(&value), sizeof value);
}

// The points as x y z in mm (float) and the intensity (ushort), as the PLY and PCD headers say.
void PutPointsMm(std::ostream& out, const Cloud& cloud) {
  for (std::size_t i = 0; i < cloud.Size(); ++i) {
    const Eigen::Vector3f p = cloud.points_m[i] * 1e3f;
    Put(out, p.x());
    Put(out, p.y());
    Put(out, p.z());
    Put(out, i < cloud.intensity.size() ? cloud.intensity[i] : std::uint16_t{0});
  }
}

bool InWindows(hw::Timestamp t,
               const std::vector<std::pair<hw::Timestamp, hw::Timestamp>>& windows) {
  if (windows.empty()) return true;
  for (const auto& [begin, end] : windows) {
    if (t >= begin && t <= end) return true;
  }
  return false;
}

}  // namespace

Cloud AssembleCloud(const std::vector<hw::Profile>& profiles, const hw::PoseHistory& X_BaseTcp,
                    const hw::Calibration& calibration,
                    const std::vector<std::pair<hw::Timestamp, hw::Timestamp>>& windows,
                    AssemblyStats* stats) {
  AssemblyStats s;
  Cloud cloud;
  const hw::Pose X_TcpScanner = calibration.X_FlangeTcp.inverse() * calibration.X_FlangeScanner;
  const hw::Timestamp offset =
      std::chrono::duration_cast<hw::Timestamp>(calibration.scanner_time_offset);
  std::optional<hw::Timestamp> last_stamp;
  std::optional<std::uint32_t> last_counter;
  // Room for every point at once: grown point by point, a full scan's vectors were copied a
  // dozen times over and each new page faulted in (a fifth of perception's time).
  std::size_t most = 0;
  for (const hw::Profile& profile : profiles) most += profile.points.size();
  cloud.points_m.reserve(most);
  cloud.intensity.reserve(most);
  cloud.profile.reserve(most);
  for (std::size_t k = 0; k < profiles.size(); ++k) {
    const hw::Profile& profile = profiles[k];
    if (last_counter) {
      const std::uint32_t expected = (*last_counter + 1) & 0xFFFFFFu;
      const std::uint32_t gap = (profile.counter - expected) & 0xFFFFFFu;
      // A counter going back (a stale profile) is no gap, and not where counting resumes.
      if (gap < 0x800000u) {
        s.counter_gaps += gap;
        last_counter = profile.counter & 0xFFFFFFu;
      }
    } else {
      last_counter = profile.counter & 0xFFFFFFu;
    }
    if (last_stamp && profile.stamp <= *last_stamp) {
      ++s.profiles_out_of_order;
      continue;
    }
    last_stamp = profile.stamp;
    const hw::Timestamp t = profile.stamp - offset;
    if (!InWindows(t, windows)) {
      ++s.profiles_outside_window;
      continue;
    }
    const std::optional<hw::Pose> X_BT = X_BaseTcp.TryAt(t);
    if (!X_BT) {
      ++s.profiles_without_pose;
      continue;
    }
    ++s.profiles_used;
    const Eigen::Isometry3f X_BaseScanner = (*X_BT * X_TcpScanner).cast<float>();
    const std::size_t before = cloud.Size();
    for (const hw::ProfilePoint& p : profile.points) {
      if (!p.Valid() || !std::isfinite(p.x_m) || !std::isfinite(p.z_m)) continue;
      cloud.points_m.push_back(X_BaseScanner * Eigen::Vector3f(p.x_m, 0.0f, p.z_m));
      cloud.intensity.push_back(p.intensity);
      cloud.profile.push_back(static_cast<std::uint32_t>(k));
    }
    if (cloud.Size() == before) ++s.profiles_dropout;
  }
  s.points = cloud.Size();
  if (stats) *stats = s;
  return cloud;
}

bool PlanView::PixelOf(const Eigen::Vector3d& p_Base, int* u, int* v) const {
  const Eigen::Vector3d q = X_BoatBase * p_Base;
  // In double and range-checked before the cast.
  const double fu = std::floor((q.x() - x0_m) / pixel_m);
  const double fv = std::floor((y0_m - q.y()) / pixel_m);
  if (!(fu >= 0 && fv >= 0 && fu < width && fv < height)) return false;
  *u = static_cast<int>(fu);
  *v = static_cast<int>(fv);
  return true;
}

PlanView MakePlanView(const Cloud& cloud, const hw::BoatConfig& boat, double pixel_m,
                      double margin_m) {
  PlanView view;
  view.pixel_m = pixel_m;
  view.x0_m = -0.5 * boat.interior_length_m - margin_m;
  view.y0_m = 0.5 * boat.interior_width_m + margin_m;
  view.width = static_cast<int>((boat.interior_length_m + 2 * margin_m) / pixel_m);
  view.height = static_cast<int>((boat.interior_width_m + 2 * margin_m) / pixel_m);
  view.X_BoatBase = boat.X_BaseBoat.inverse();
  view.height_m.assign(static_cast<std::size_t>(view.width) * static_cast<std::size_t>(view.height),
                       std::numeric_limits<float>::quiet_NaN());
  for (const Eigen::Vector3f& p : cloud.points_m) {
    int u = 0;
    int v = 0;
    if (!p.allFinite() || !view.PixelOf(p.cast<double>(), &u, &v)) continue;
    const float z = static_cast<float>((view.X_BoatBase * p.cast<double>()).z());
    float& cell = view.height_m[static_cast<std::size_t>(v) * static_cast<std::size_t>(view.width) +
                                static_cast<std::size_t>(u)];
    if (std::isnan(cell) || z > cell) cell = z;
  }
  return view;
}

void WritePly(const Cloud& cloud, const std::filesystem::path& file) {
  std::ostringstream out(std::ios::binary);
  out << "ply\nformat binary_little_endian 1.0\ncomment binpick scan, robot base frame, mm\n"
      << "element vertex " << cloud.Size() << "\n"
      << "property float x\nproperty float y\nproperty float z\nproperty ushort intensity\n"
      << "end_header\n";
  PutPointsMm(out, cloud);
  Close(out, file);
}

void WritePcd(const Cloud& cloud, const std::filesystem::path& file) {
  std::ostringstream out(std::ios::binary);
  out << "# .PCD v0.7 - binpick scan, robot base frame, mm\nVERSION 0.7\n"
      << "FIELDS x y z intensity\nSIZE 4 4 4 2\nTYPE F F F U\nCOUNT 1 1 1 1\n"
      << "WIDTH " << cloud.Size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
      << "POINTS " << cloud.Size() << "\nDATA binary\n";
  PutPointsMm(out, cloud);
  Close(out, file);
}

void WriteProfiles(const std::vector<hw::Profile>& profiles, const std::filesystem::path& file) {
  const std::uint32_t n =
      profiles.empty() ? 0u : static_cast<std::uint32_t>(profiles[0].points.size());
  for (std::size_t k = 0; k < profiles.size(); ++k) {
    if (profiles[k].points.size() != n) {
      throw Error("profiles: profile " + std::to_string(k) + " has " +
                  std::to_string(profiles[k].points.size()) + " points, the first " +
                  std::to_string(n) + "; a scan has one point count");
    }
  }
  std::ostringstream out(std::ios::binary);
  out.write(kProfilesMagic, sizeof kProfilesMagic);
  Put(out, n);
  Put(out, static_cast<std::uint32_t>(profiles.size()));
  for (const hw::Profile& profile : profiles) {
    Put(out, static_cast<std::int64_t>(profile.stamp.count()));
    Put(out, profile.counter);
    for (const hw::ProfilePoint& p : profile.points) {
      Put(out, p.x_m);
      Put(out, p.z_m);
      Put(out, p.intensity);
    }
  }
  Close(out, file);
}

std::vector<hw::Profile> ParseProfiles(std::string_view bytes, const std::string& name) {
  std::size_t at = 0;
  const auto fail = [&](const std::string& what) {
    throw Error(name + " at byte " + std::to_string(at) + ": " + what);
  };
  const auto get = [&](auto& value, const char* what) {
    if (bytes.size() - at < sizeof value) fail(std::string("the file ends inside ") + what);
    std::memcpy(&value, bytes.data() + at, sizeof value);
    at += sizeof value;
  };
  if (bytes.size() < sizeof kProfilesMagic ||
      std::memcmp(bytes.data(), kProfilesMagic, sizeof kProfilesMagic) != 0)
    fail("not a binpick profile file (it starts with \"BPPROF01\")");
  at = sizeof kProfilesMagic;
  std::uint32_t points = 0;
  std::uint32_t count = 0;
  get(points, "the header");
  get(count, "the header");
  if (points < 1 || points > kMaxProfilePoints)
    fail(std::to_string(points) + " points per profile: a profile has 1 to " +
         std::to_string(kMaxProfilePoints));
  // The size the header promises is the file's, to the byte, before anything is allocated.
  const std::uint64_t record = 12u + 10u * static_cast<std::uint64_t>(points);
  const std::uint64_t promised = 16u + record * count;
  if (promised != bytes.size()) {
    at = 8;
    fail("the header promises " + std::to_string(count) + " profiles of " + std::to_string(points) +
         " points (" + std::to_string(promised) + " bytes), the file has " +
         std::to_string(bytes.size()) +
         (promised < bytes.size() ? ": trailing bytes" : ": it is cut short"));
  }
  std::vector<hw::Profile> profiles(count);
  for (std::uint32_t k = 0; k < count; ++k) {
    hw::Profile& profile = profiles[k];
    std::int64_t stamp = 0;
    get(stamp, "a profile's stamp");
    if (stamp < 0) {
      at -= sizeof stamp;
      fail("profile " + std::to_string(k) + " is stamped " + std::to_string(stamp) +
           " ns: a scanner stamp is not before its clock's epoch");
    }
    profile.stamp = hw::Timestamp(stamp);
    get(profile.counter, "a profile's counter");
    profile.points.resize(points);
    for (std::uint32_t j = 0; j < points; ++j) {
      hw::ProfilePoint& p = profile.points[j];
      get(p.x_m, "a point");
      get(p.z_m, "a point");
      get(p.intensity, "a point");
      // NaN z is "no reflection" (its x is then not used); anything else must be finite.
      if (std::isinf(p.z_m) || (!std::isnan(p.z_m) && !std::isfinite(p.x_m))) {
        at -= 10;
        fail("profile " + std::to_string(k) + " point " + std::to_string(j) + " is (" +
             std::to_string(p.x_m) + ", " + std::to_string(p.z_m) +
             ") m: a point is finite, or has z NaN (no reflection)");
      }
    }
  }
  return profiles;
}

std::vector<hw::Profile> ReadProfiles(const std::filesystem::path& file) {
  return ParseProfiles(hw::ReadRegularFile(file, kMaxProfileFileBytes), file.string());
}

void WritePosesCsv(const hw::PoseHistory& poses, const std::filesystem::path& file) {
  std::ostringstream out;
  out << "stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n";
  char line[200];
  for (std::size_t i = 0; i < poses.Size(); ++i) {
    const hw::TimedPose& s = poses.Sample(i);
    const hw::KukaPose k = hw::ToKuka(s.pose);
    std::snprintf(line, sizeof line, "%lld,%.4f,%.4f,%.4f,%.5f,%.5f,%.5f\n",
                  static_cast<long long>(s.stamp.count()), k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg,
                  k.c_deg);
    out << line;
  }
  Close(out, file);
}

hw::PoseHistory ParsePosesCsv(std::string_view text, const std::string& name) {
  hw::PoseHistory poses(0, std::chrono::milliseconds(100));
  int number = 0;
  std::size_t begin = 0;
  const auto fail = [&](const std::string& what) {
    throw Error(name + ":" + std::to_string(number) + ": " + what);
  };
  while (begin < text.size()) {
    std::size_t end = text.find('\n', begin);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(begin, end - begin);
    begin = end + 1;
    ++number;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.remove_suffix(1);
    if (number == 1) {
      if (line != "stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg")
        fail("expected the header stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg");
      continue;
    }
    if (line.empty()) continue;
    std::vector<std::string_view> fields;
    for (std::size_t from = 0;;) {
      const std::size_t comma = line.find(',', from);
      fields.push_back(line.substr(from, comma == std::string_view::npos ? comma : comma - from));
      if (comma == std::string_view::npos) break;
      from = comma + 1;
    }
    if (fields.size() != 7)
      fail("expected 7 fields (stamp_ns and X Y Z A B C), got " + std::to_string(fields.size()));
    const Result<std::int64_t> stamp = ParseInteger(fields[0], 0);
    if (!stamp) fail("stamp_ns: " + stamp.Error() + " (a stamp is not before its clock's epoch)");
    double v[6] = {};
    const char* const names[6] = {"x_mm", "y_mm", "z_mm", "a_deg", "b_deg", "c_deg"};
    for (int i = 0; i < 6; ++i) {
      // Positions within 10 m of the base, KUKA angles within a turn either way.
      const Result<double> r = i < 3 ? ParseReal(fields[i + 1], -1e4, 1e4, "mm")
                                     : ParseReal(fields[i + 1], -360, 360, "deg");
      if (!r) fail(std::string(names[i]) + ": " + r.Error());
      v[i] = *r;
    }
    const hw::Timestamp t(*stamp);
    if (!poses.Empty() && t <= poses.End())
      fail("stamp " + std::to_string(*stamp) + " ns is not after the line before's");
    poses.Append(t, hw::FromKuka({v[0], v[1], v[2], v[3], v[4], v[5]}));
  }
  if (number == 0) fail("the file is empty (expected the header, then one pose a line)");
  if (poses.Empty()) {
    number = 1;
    fail("no poses: the file has its header only");
  }
  return poses;
}

hw::PoseHistory ReadPosesCsv(const std::filesystem::path& file) {
  return ParsePosesCsv(hw::ReadRegularFile(file, kMaxPosesFileBytes), file.string());
}

}  // namespace binpick::perception

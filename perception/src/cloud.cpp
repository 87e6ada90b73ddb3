#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <string>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/pose.hpp>
#include <binpick/perception/cloud.hpp>

namespace binpick::perception {

static_assert(std::endian::native == std::endian::little,
              "the scan files are little endian and written as the machine holds them");

namespace {

constexpr char kProfilesMagic[8] = {'B', 'P', 'P', 'R', 'O', 'F', '0', '1'};

std::ofstream OpenForWriting(const std::filesystem::path& file) {
  std::ofstream out(file, std::ios::binary);
  if (!out) throw Error("cannot write " + file.string());
  return out;
}

void Close(std::ofstream& out, const std::filesystem::path& file) {
  out.close();  // a failure to flush (disk full) shows only here
  if (!out) throw Error("cannot write " + file.string());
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
    for (const hw::ProfilePoint& p : profile.points) {
      if (!p.Valid() || !std::isfinite(p.x_m)) continue;
      cloud.points_m.push_back(X_BaseScanner * Eigen::Vector3f(p.x_m, 0.0f, p.z_m));
      cloud.intensity.push_back(p.intensity);
      cloud.profile.push_back(static_cast<std::uint32_t>(k));
    }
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
  std::ofstream out = OpenForWriting(file);
  out << "ply\nformat binary_little_endian 1.0\ncomment binpick scan, robot base frame, mm\n"
      << "element vertex " << cloud.Size() << "\n"
      << "property float x\nproperty float y\nproperty float z\nproperty ushort intensity\n"
      << "end_header\n";
  PutPointsMm(out, cloud);
  Close(out, file);
}

void WritePcd(const Cloud& cloud, const std::filesystem::path& file) {
  std::ofstream out = OpenForWriting(file);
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
  std::ofstream out = OpenForWriting(file);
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

std::vector<hw::Profile> ReadProfiles(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("cannot open " + file.string());
  auto fail = [&](const std::string& what) {
    const auto at = in ? static_cast<long long>(in.tellg()) : -1LL;
    throw Error(file.string() + (at >= 0 ? " at byte " + std::to_string(at) : std::string()) +
                ": " + what);
  };
  auto get = [&](auto& value, const char* what) {
    in.read(reinterpret_cast<char*>(&value), sizeof value);
    if (!in) fail(std::string("the file ends inside ") + what);
  };
  char magic[8] = {};
  in.read(magic, sizeof magic);
  if (!in || std::memcmp(magic, kProfilesMagic, sizeof magic) != 0)
    fail("not a binpick profile file (it starts with \"BPPROF01\")");
  std::uint32_t points = 0;
  std::uint32_t count = 0;
  get(points, "the header");
  get(count, "the header");
  if (points > 4096) fail(std::to_string(points) + " points per profile: at most 4096");
  // The size the header promises must be there before anything is allocated for it.
  const std::uint64_t record = 12u + 10u * static_cast<std::uint64_t>(points);
  std::error_code error;
  const std::uintmax_t size = std::filesystem::file_size(file, error);
  if (!error && size < 16u + record * count) {
    fail("the header promises " + std::to_string(count) + " profiles of " + std::to_string(points) +
         " points (" + std::to_string(16u + record * count) + " bytes), the file has " +
         std::to_string(size));
  }
  // A file whose size is not known (a pipe) is taken as it comes: memory grows with what is
  // read, not with what the header promises.
  std::vector<hw::Profile> profiles;
  profiles.reserve(error ? std::min<std::uint32_t>(count, 4096u) : count);
  for (std::uint32_t k = 0; k < count; ++k) {
    hw::Profile& profile = profiles.emplace_back();
    std::int64_t stamp = 0;
    get(stamp, "a profile's stamp");
    profile.stamp = hw::Timestamp(stamp);
    get(profile.counter, "a profile's counter");
    profile.points.resize(points);
    for (hw::ProfilePoint& p : profile.points) {
      get(p.x_m, "a point");
      get(p.z_m, "a point");
      get(p.intensity, "a point");
    }
  }
  return profiles;
}

void WritePosesCsv(const hw::PoseHistory& poses, const std::filesystem::path& file) {
  std::ofstream out(file);
  if (!out) throw Error("cannot write " + file.string());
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
  out.close();
  if (!out) throw Error("cannot write " + file.string());
}

hw::PoseHistory ReadPosesCsv(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw Error("cannot open " + file.string());
  hw::PoseHistory poses(0, std::chrono::milliseconds(100));
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (number == 1) {
      if (line.rfind("stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg", 0) != 0) {
        throw Error(file.string() +
                    ":1: expected the header "
                    "stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg");
      }
      continue;
    }
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty()) continue;
    long long stamp = 0;
    hw::KukaPose k;
    char extra = 0;
    if (std::sscanf(line.c_str(), "%lld,%lf,%lf,%lf,%lf,%lf,%lf%c", &stamp, &k.x_mm, &k.y_mm,
                    &k.z_mm, &k.a_deg, &k.b_deg, &k.c_deg, &extra) != 7) {
      throw Error(file.string() + ":" + std::to_string(number) +
                  ": expected 7 numbers (stamp_ns and X Y Z A B C), got '" + line + "'");
    }
    for (const double v : {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg}) {
      if (!std::isfinite(v)) {
        throw Error(file.string() + ":" + std::to_string(number) + ": '" + line +
                    "' has a value that is not a finite number");
      }
    }
    const hw::Timestamp t(stamp);
    if (!poses.Empty() && t <= poses.End()) {
      throw Error(file.string() + ":" + std::to_string(number) + ": stamp " +
                  std::to_string(stamp) + " ns is not after the line before's");
    }
    poses.Append(t, hw::FromKuka(k));
  }
  return poses;
}

}  // namespace binpick::perception

// Profiles and poses to the base-frame cloud, and the scan files: known poses, known points.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/perception/cloud.hpp>

namespace binpick::perception {
namespace {

using std::chrono::milliseconds;

hw::Calibration TestCalibration() {
  hw::Calibration c;
  c.X_FlangeTcp = hw::FromKuka({0, 0, 180, 90, 0, 0});
  c.X_FlangeScanner = hw::FromKuka({-70, 0, 120, 0, 0, 0});
  return c;
}

// The TCP pointing down, moving along base x at 50 mm/s from x = 600 mm, sampled every 12 ms.
hw::PoseHistory Sweep(double seconds) {
  hw::PoseHistory h;
  for (int k = 0; k * 0.012 <= seconds; ++k) {
    const double t = k * 0.012;
    h.Append(hw::FromSeconds(t), hw::FromKuka({600 + 50 * t, 0, 300, 180, 0, 180}));
  }
  return h;
}

hw::Profile OnePointProfile(double stamp_s, float x_m, float z_m) {
  hw::Profile p;
  p.stamp = hw::FromSeconds(stamp_s);
  p.points.resize(4);  // three without a reflection
  p.points[2].x_m = x_m;
  p.points[2].z_m = z_m;
  p.points[2].intensity = 300;
  return p;
}

TEST(AssembleCloud, PointsLandWhereThePoseAndTheMountSay) {
  const hw::Calibration cal = TestCalibration();
  const hw::PoseHistory poses = Sweep(2.0);
  // Taken at 0.503 s on the pose clock: between two pose samples.
  const Cloud cloud = AssembleCloud({OnePointProfile(0.503, 0.01f, 0.1f)}, poses, cal);
  ASSERT_EQ(cloud.Size(), 1u);
  const hw::Pose X_BaseTcp = hw::FromKuka({600 + 50 * 0.503, 0, 300, 180, 0, 180});
  const Eigen::Vector3d expected =
      X_BaseTcp * cal.X_FlangeTcp.inverse() * cal.X_FlangeScanner * Eigen::Vector3d(0.01, 0.0, 0.1);
  EXPECT_LT((cloud.points_m[0].cast<double>() - expected).norm(), 1e-6);
  EXPECT_EQ(cloud.intensity[0], 300);
  EXPECT_EQ(cloud.profile[0], 0u);
}

TEST(AssembleCloud, TheCalibratedTimeOffsetTakesProfilesToThePoseClock) {
  hw::Calibration cal = TestCalibration();
  const hw::PoseHistory poses = Sweep(2.0);
  // The scanner's clock runs 8 ms ahead: the profile taken at 1.000 s says 1.008 s.
  const std::vector<hw::Profile> profiles = {OnePointProfile(1.008, 0.0f, 0.1f)};
  cal.scanner_time_offset = std::chrono::microseconds(8000);
  const Cloud right = AssembleCloud(profiles, poses, cal);
  cal.scanner_time_offset = std::chrono::microseconds(0);
  const Cloud wrong = AssembleCloud(profiles, poses, cal);
  ASSERT_EQ(right.Size(), 1u);
  ASSERT_EQ(wrong.Size(), 1u);
  const Eigen::Vector3d truth = hw::FromKuka({650, 0, 300, 180, 0, 180}) *
                                cal.X_FlangeTcp.inverse() * cal.X_FlangeScanner *
                                Eigen::Vector3d(0.0, 0.0, 0.1);
  EXPECT_LT((right.points_m[0].cast<double>() - truth).norm(), 1e-6);
  // Uncorrected, the point is off by the sweep speed times the offset: 0.4 mm along x.
  const Eigen::Vector3d error = wrong.points_m[0].cast<double>() - truth;
  EXPECT_NEAR(error.x(), 0.05 * 0.008, 1e-6);
  EXPECT_NEAR(error.y(), 0.0, 1e-6);
  EXPECT_NEAR(error.z(), 0.0, 1e-6);
}

TEST(AssembleCloud, ProfilesWithoutAPoseOrOutsideTheSweepAreCountedNotGuessed) {
  const hw::PoseHistory poses = Sweep(1.0);
  const std::vector<hw::Profile> profiles = {
      OnePointProfile(-1.0, 0.0f, 0.1f),  // before the sweep
      OnePointProfile(0.2, 0.0f, 0.1f), OnePointProfile(0.6, 0.0f, 0.1f),
      OnePointProfile(5.0, 0.0f, 0.1f)};  // after the pose stream
  AssemblyStats stats;
  const Cloud cloud = AssembleCloud(profiles, poses, TestCalibration(),
                                    {{hw::FromSeconds(0.5), hw::FromSeconds(10.0)}}, &stats);
  EXPECT_EQ(cloud.Size(), 1u);
  EXPECT_EQ(stats.profiles_used, 1u);
  EXPECT_EQ(stats.profiles_outside_window, 2u);  // 0.2 s and -1 s
  EXPECT_EQ(stats.profiles_without_pose, 1u);    // 5 s
  EXPECT_EQ(stats.points, 1u);
}

TEST(AssembleCloud, ProfilesOutOfOrderAndLostOnesAreReported) {
  std::vector<hw::Profile> profiles;
  for (const auto& [stamp, counter] :
       std::vector<std::pair<double, std::uint32_t>>{{0.10, 0xFFFFFE},
                                                     {0.11, 0xFFFFFF},
                                                     {0.12, 0},
                                                     {0.15, 3},  // 1 and 2 lost
                                                     {0.14, 4},  // stamped too early
                                                     {0.16, 5}}) {
    hw::Profile p = OnePointProfile(stamp, 0.0f, 0.1f);
    p.counter = counter;
    profiles.push_back(p);
  }
  AssemblyStats stats;
  const Cloud cloud = AssembleCloud(profiles, Sweep(1.0), TestCalibration(), {}, &stats);
  EXPECT_EQ(stats.counter_gaps, 2u);  // across the 24-bit wrap too (the early one is no gap)
  EXPECT_EQ(stats.profiles_out_of_order, 1u);
  EXPECT_EQ(stats.profiles_used, 5u);
  EXPECT_EQ(cloud.Size(), 5u);
}

class ScanFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("binpick_cloud_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

TEST_F(ScanFiles, ProfilesRoundTripBitForBit) {
  std::vector<hw::Profile> profiles;
  for (int k = 0; k < 3; ++k) {
    hw::Profile p = OnePointProfile(0.01 * k, 0.001f * static_cast<float>(k),
                                    0.095f + 1e-6f * static_cast<float>(k));
    p.counter = 0xFFFFFEu + static_cast<std::uint32_t>(k);
    profiles.push_back(p);
  }
  WriteProfiles(profiles, dir_ / "p.bin");
  const std::vector<hw::Profile> back = ReadProfiles(dir_ / "p.bin");
  ASSERT_EQ(back.size(), profiles.size());
  for (std::size_t k = 0; k < back.size(); ++k) {
    EXPECT_EQ(back[k].stamp, profiles[k].stamp);
    EXPECT_EQ(back[k].counter, profiles[k].counter);
    ASSERT_EQ(back[k].points.size(), 4u);
    for (std::size_t i = 0; i < 4; ++i) {
      EXPECT_EQ(back[k].points[i].Valid(), profiles[k].points[i].Valid());
      if (!back[k].points[i].Valid()) continue;
      EXPECT_EQ(back[k].points[i].x_m, profiles[k].points[i].x_m);
      EXPECT_EQ(back[k].points[i].z_m, profiles[k].points[i].z_m);
      EXPECT_EQ(back[k].points[i].intensity, profiles[k].points[i].intensity);
    }
  }
}

TEST_F(ScanFiles, DamagedProfileFilesSayWhatAndWhere) {
  std::vector<hw::Profile> profiles(5, OnePointProfile(0.1, 0.0f, 0.1f));
  WriteProfiles(profiles, dir_ / "p.bin");
  const auto size = std::filesystem::file_size(dir_ / "p.bin");
  auto message_of = [](const std::filesystem::path& file) {
    try {
      ReadProfiles(file);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  // Cut short: the header promises more than there is.
  std::filesystem::resize_file(dir_ / "p.bin", size - 7);
  const std::string cut = message_of(dir_ / "p.bin");
  EXPECT_NE(cut.find("the header promises 5 profiles of 4 points"), std::string::npos) << cut;
  EXPECT_NE(cut.find((dir_ / "p.bin").string()), std::string::npos) << cut;
  // Not a profile file at all.
  std::ofstream(dir_ / "q.bin") << "ply\nformat ascii 1.0\n";
  EXPECT_NE(message_of(dir_ / "q.bin").find("not a binpick profile file"), std::string::npos);
  EXPECT_NE(message_of(dir_ / "missing.bin").find("cannot open"), std::string::npos);
  // Mixed point counts cannot be written as one scan.
  profiles[3].points.resize(8);
  EXPECT_THROW(WriteProfiles(profiles, dir_ / "r.bin"), Error);
}

TEST_F(ScanFiles, APipeOrADirectoryIsRefusedAtOnceNotWaitedOn) {
  // A FIFO with no writer would block a reader for ever: it is refused before it is opened.
  const std::filesystem::path fifo = dir_ / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::filesystem::path& p : {fifo, dir_}) {
    for (int reader = 0; reader < 2; ++reader) {
      std::string message = "no error";
      try {
        if (reader == 0) ReadProfiles(p);
        if (reader == 1) ReadPosesCsv(p);
      } catch (const Error& e) {
        message = e.what();
      }
      EXPECT_NE(message.find(p == fifo ? "is a FIFO (a pipe), not a regular file"
                                       : "is a directory, not a regular file"),
                std::string::npos)
          << message;
      EXPECT_NE(message.find(p.string()), std::string::npos) << message;
    }
  }
}

// The headers CloudCompare and PCL read, and exactly the binary payload they announce.
TEST_F(ScanFiles, PlyAndPcdAnnounceWhatTheyHold) {
  Cloud cloud;
  for (int i = 0; i < 10; ++i) {
    cloud.points_m.emplace_back(0.75f, 0.001f * static_cast<float>(i), 0.1f);
    cloud.intensity.push_back(static_cast<std::uint16_t>(100 + i));
    cloud.profile.push_back(0);
  }
  WritePly(cloud, dir_ / "c.ply");
  WritePcd(cloud, dir_ / "c.pcd");
  auto read = [](const std::filesystem::path& f) {
    std::ifstream in(f, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  const std::string ply = read(dir_ / "c.ply");
  const std::size_t ply_header = ply.find("end_header\n") + 11;
  EXPECT_EQ(ply.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_NE(ply.find("\nelement vertex 10\n"), std::string::npos);
  EXPECT_EQ(ply.size() - ply_header, 10u * 14u);
  float first[3];
  std::memcpy(first, ply.data() + ply_header, sizeof first);
  EXPECT_FLOAT_EQ(first[0], 750.0f);  // mm
  EXPECT_FLOAT_EQ(first[2], 100.0f);
  const std::string pcd = read(dir_ / "c.pcd");
  EXPECT_NE(pcd.find("FIELDS x y z intensity\nSIZE 4 4 4 2\nTYPE F F F U\n"), std::string::npos);
  EXPECT_NE(pcd.find("POINTS 10\nDATA binary\n"), std::string::npos);
  EXPECT_EQ(pcd.size() - (pcd.find("DATA binary\n") + 12), 10u * 14u);
}

TEST_F(ScanFiles, PosesCsvReadsBackAndSaysWhereItIsWrong) {
  WritePosesCsv(Sweep(0.1), dir_ / "poses.csv");
  const hw::PoseHistory back = ReadPosesCsv(dir_ / "poses.csv");
  EXPECT_EQ(back.Size(), Sweep(0.1).Size());
  EXPECT_LT((back.At(hw::FromSeconds(0.05)).translation() -
             Sweep(0.1).At(hw::FromSeconds(0.05)).translation())
                .norm(),
            1e-6);
  auto message_of = [&](const std::string& text) {
    std::ofstream(dir_ / "bad.csv") << text;
    try {
      ReadPosesCsv(dir_ / "bad.csv");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string header = "stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\r\n";
  EXPECT_EQ(message_of(header + "0,1,2,3,4,5,6\r\n12,1,2,3,4,5,6\r\n"), "no error")  // CRLF
      << message_of(header + "0,1,2,3,4,5,6\r\n");
  EXPECT_NE(message_of(header + "0,1,2,3,4,5,6\n0,1,2,3,4,5,6\n").find("bad.csv:3: stamp 0 ns"),
            std::string::npos);
  EXPECT_NE(message_of(header + "0,1,nan,3,4,5,6\n").find("bad.csv:2:"), std::string::npos);
  EXPECT_NE(message_of("x,y\n").find("bad.csv:1: expected the header"), std::string::npos);
}

TEST_F(ScanFiles, PosesCsvHasUnitsInItsHeader) {
  WritePosesCsv(Sweep(0.024), dir_ / "poses.csv");
  std::ifstream in(dir_ / "poses.csv");
  std::string header, first;
  std::getline(in, header);
  std::getline(in, first);
  EXPECT_EQ(header, "stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg");
  EXPECT_EQ(first.rfind("0,600.0000,0.0000,300.0000,", 0), 0u) << first;
}

}  // namespace
}  // namespace binpick::perception

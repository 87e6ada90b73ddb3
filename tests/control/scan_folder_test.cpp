// binpick detect on scan folders that are broken in each known way: each case named, never an
// empty boat; a failed run leaves none of its outputs and none of an earlier run's. The folders
// are made here with known stamps and poses (perception's writers), so every answer is known.
#include "scan_folder.hpp"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <binpick/control/cli.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/perception/cloud.hpp>

#include "calibration_session.hpp"
#include "test_cli.hpp"

namespace binpick::control {
namespace {

const std::string kConfig = std::string(BINPICK_SCENES_DIR) + "/cell.yaml";

using test::Binpick;
using test::CliRun;

// Poses every 12 ms from `from_s` to `to_s`: the TCP 300 mm above the base, pointing down.
hw::PoseHistory Poses(double from_s, double to_s) {
  hw::PoseHistory h;
  for (double t = from_s; t <= to_s + 1e-9; t += 0.012)
    h.Append(hw::FromSeconds(t), hw::FromKuka({600 + 50 * t, 0, 300, 180, 0, 180}));
  return h;
}

// `n` profiles every 10 ms from 0.1 s, each with `valid` points 0.1 m from the scanner.
std::vector<hw::Profile> Profiles(int n, int valid = 8) {
  std::vector<hw::Profile> out;
  for (int k = 0; k < n; ++k) {
    hw::Profile p;
    p.stamp = hw::FromSeconds(0.1 + 0.01 * k);
    p.counter = static_cast<std::uint32_t>(k);
    p.points.resize(8);
    for (int j = 0; j < valid; ++j) {
      p.points[static_cast<std::size_t>(j)].x_m = 0.001f * static_cast<float>(j);
      p.points[static_cast<std::size_t>(j)].z_m = 0.1f;
    }
    out.push_back(p);
  }
  return out;
}

class DetectInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("binpick_detect_input_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    // An earlier run's outputs: a failed run must not leave them to pass for its own.
    hw::WriteFileWhole(dir_ / "detections.json", "{\"old\": true}\n");
    hw::WriteFileWhole(dir_ / "detections.png", "old");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  void Write(const std::vector<hw::Profile>& profiles, const hw::PoseHistory& poses,
             const std::string& scan_json = "") {
    perception::WriteProfiles(profiles, dir_ / "profiles.bin");
    perception::WritePosesCsv(poses, dir_ / "poses.csv");
    if (!scan_json.empty()) hw::WriteFileWhole(dir_ / "scan.json", scan_json);
  }
  CliRun Detect() { return Binpick({"detect", "--config", kConfig, "--in", dir_.string()}); }
  // A failure: exit 1, `what` said, no outputs at all.
  void ExpectRefused(const std::string& what) {
    const CliRun r = Detect();
    EXPECT_EQ(r.code, kExitFailure) << r.out << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("nothing written"), std::string::npos) << r.err;
    EXPECT_EQ(r.out.find("the boat is empty"), std::string::npos) << r.out;
    EXPECT_FALSE(std::filesystem::exists(dir_ / "detections.json"));
    EXPECT_FALSE(std::filesystem::exists(dir_ / "detections.png"));
    int staging = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir_))
      staging += e.path().filename().string().starts_with(".binpick-staging");
    EXPECT_EQ(staging, 0);
  }

  std::filesystem::path dir_;
};

TEST_F(DetectInput, AnEmptyBoatIsTheOnlyEmptyAnswerAndItsOutputsAreWrittenTogether) {
  Write(Profiles(50), Poses(0.0, 1.0));
  const CliRun r = Detect();
  EXPECT_EQ(r.code, kExitOk) << r.err;
  EXPECT_NE(r.out.find("0 pellets detected"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("the boat is empty"), std::string::npos) << r.out;
  std::ifstream json(dir_ / "detections.json");
  const std::string text{std::istreambuf_iterator<char>(json), std::istreambuf_iterator<char>()};
  EXPECT_EQ(text.find("\"old\""), std::string::npos) << text;
  EXPECT_GT(std::filesystem::file_size(dir_ / "detections.png"), 3u);
}

TEST_F(DetectInput, NoProfileMatchingAPoseIsNamedWithBothClocks) {
  Write(Profiles(50), Poses(10.0, 11.0));
  ExpectRefused("no profile matched a pose");
}

TEST_F(DetectInput, EveryProfileADropoutIsNamed) {
  Write(Profiles(50, 0), Poses(0.0, 1.0));
  ExpectRefused("every profile is a dropout");
}

TEST_F(DetectInput, StampsThatDoNotRiseAreNamed) {
  std::vector<hw::Profile> zero = Profiles(50);
  for (hw::Profile& p : zero) p.stamp = hw::Timestamp(0);
  Write(zero, Poses(0.0, 1.0));
  ExpectRefused("stamped at or before the one before");
}

TEST_F(DetectInput, APoseFileWithItsHeaderOnlyOrCutShortIsNamed) {
  Write(Profiles(50), Poses(0.0, 1.0));
  hw::WriteFileWhole(dir_ / "poses.csv", "stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n");
  ExpectRefused("poses.csv:1: no poses");
  // Poses for the first fifth of the profiles only: detections, with a warning.
  Write(Profiles(50), Poses(0.0, 0.2));
  const CliRun r = Detect();
  EXPECT_EQ(r.code, kExitOk) << r.err;
  EXPECT_NE(r.err.find("warning: only 10 of 50 profiles on the sweeps (20 %) have a pose"),
            std::string::npos)
      << r.err;
}

TEST_F(DetectInput, SweepWindowsThatAreReversedOrOverlapOrMissingAreNamed) {
  Write(Profiles(50), Poses(0.0, 1.0),
        R"({"lanes": [{"sweep_begin_ns": 500000000, "sweep_end_ns": 100000000}]})");
  ExpectRefused("lanes[0]: the sweep begins at 500000000 ns, not before it ends");
  Write(Profiles(50), Poses(0.0, 1.0),
        R"({"lanes": [{"sweep_begin_ns": 0, "sweep_end_ns": 500000000},
                      {"sweep_begin_ns": 400000000, "sweep_end_ns": 900000000}]})");
  ExpectRefused("lanes[1]: the sweep begins at 400000000 ns, before the one before ends");
  Write(Profiles(50), Poses(0.0, 1.0), R"({"lanes": [{"sweep_begin_ns": 0}]})");
  ExpectRefused("lanes[0]: sweep_end_ns is missing");
  Write(Profiles(50), Poses(0.0, 1.0), R"({"lanes": []})");
  ExpectRefused("lanes: the list is empty");
  Write(Profiles(50), Poses(0.0, 1.0),
        R"({"lanes": [{"sweep_begin_ns": 2000000000, "sweep_end_ns": 3000000000}]})");
  ExpectRefused("no profile lies in a sweep window");
}

TEST_F(DetectInput, AFifoInPlaceOfAFileIsRefusedWithoutWaiting) {
  Write(Profiles(50), Poses(0.0, 1.0));
  std::filesystem::remove(dir_ / "profiles.bin");
  ASSERT_EQ(::mkfifo((dir_ / "profiles.bin").c_str(), 0600), 0);
  ExpectRefused("profiles.bin is a FIFO (a pipe), not a regular file");
}

// profiles.bin damaged in each way its header and its points can be: each refused at its byte.
TEST_F(DetectInput, AProfileFileThatDisagreesWithItselfIsRefusedAtTheByte) {
  Write(Profiles(3), Poses(0.0, 1.0));
  std::ifstream in(dir_ / "profiles.bin", std::ios::binary);
  const std::string good{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const auto with_u32 = [&](std::size_t at, std::uint32_t v) {
    std::string b = good;
    std::memcpy(&b[at], &v, sizeof v);
    return b;
  };
  const auto with_f32 = [&](std::size_t at, float v) {
    std::string b = good;
    std::memcpy(&b[at], &v, sizeof v);
    return b;
  };
  // Profile 0's first point: after the 16-byte header, the 8-byte stamp and the 4-byte counter.
  const std::size_t point = 16 + 12;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {with_u32(8, 0), "0 points per profile: a profile has 1 to 4096"},
      {with_u32(8, 5000), "5000 points per profile"},
      {with_u32(8, 9), "the file has " + std::to_string(good.size()) + ": it is cut short"},
      {with_u32(12, 2), "trailing bytes"},
      {good + "x", "trailing bytes"},
      {good.substr(0, good.size() - 5), "it is cut short"},
      {with_f32(point + 4, INFINITY), "profile 0 point 0 is"},
      {with_f32(point, -INFINITY), "a point is finite, or has z NaN"},
      {"BPPROF02" + good.substr(8), "not a binpick profile file"},
      {"", "not a binpick profile file"},
  };
  for (const auto& [bytes, what] : cases) {
    try {
      perception::ParseProfiles(bytes, "profiles.bin");
      ADD_FAILURE() << "accepted: " << what;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("profiles.bin at byte "), std::string::npos) << e.what();
    }
  }
  // A profile without a reflection (z NaN) is the documented dropout, not damage.
  EXPECT_NO_THROW(perception::ParseProfiles(with_f32(point + 4, NAN), "profiles.bin"));
}

TEST(PosesCsv, EveryFieldIsAStrictNumberAndEveryProblemNamesItsLine) {
  const std::string head = "stamp_ns,x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "p.csv:0: the file is empty"},
      {"x\n", "p.csv:1: expected the header"},
      {head + "1,nan,0,0,0,0,0\n", "p.csv:2: x_mm: 'nan' is not a decimal number"},
      {head + "1,0,0,0,1e20,0,0\n", "p.csv:2: a_deg: '1e20' deg is outside -360 to 360 deg"},
      {head + "1,0,0,1e9,0,0,0\n", "p.csv:2: z_mm: '1e9' mm is outside"},
      {head + "1,0,0,,0,0,0\n", "p.csv:2: z_mm: an empty text is not a number"},
      {head + "1,0,0,0,0,0\n", "p.csv:2: expected 7 fields"},
      {head + "1,0,0,0,0,0,0,7\n", "p.csv:2: expected 7 fields"},
      {head + "-5,0,0,0,0,0,0\n", "p.csv:2: stamp_ns: '-5' is outside 0 to"},
      {head + "1e9,0,0,0,0,0,0\n", "p.csv:2: stamp_ns: '1e9' is not an integer"},
      {head + "5,0,0,0,0,0,0\n5,0,0,0,0,0,0\n", "p.csv:3: stamp 5 ns is not after"},
      {head, "p.csv:1: no poses"},
  };
  for (const auto& [text, what] : cases) {
    try {
      perception::ParsePosesCsv(text, "p.csv");
      ADD_FAILURE() << "accepted: " << what;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(perception::ParsePosesCsv(head + "5,1,2,3,4,5,6\r\n\n", "p.csv").Size(), 1u);
}

// The calibration records: numbers as strict as the text readers' (the fuzzer's third find: a
// float where a stamp belongs was converted to an integer, undefined behaviour), file names
// that stay in the folder.
TEST(CalibrationRecords, NumbersAreStrictAndImageNamesStayInTheFolder) {
  using internal::ParseSweepsJson;
  using internal::ParseViewsJson;
  const std::string sphere = R"("sphere": {"centre_planned_mm": [650, 0, 80], "diameter_mm": 30})";
  EXPECT_NO_THROW(ParseSweepsJson(
      R"({"sweeps": [{"sweep_begin_ns": 1, "sweep_end_ns": 9}], )" + sphere + "}", "s.json"));
  const std::vector<std::pair<std::string, std::string>> sweeps = {
      {R"({"sweeps": [{"sweep_begin_ns": 1, "sweep_end_ns": 9e136}], )" + sphere + "}",
       "sweep_end_ns: expected an integer"},
      {R"({"sweeps": [{"sweep_begin_ns": 1, "sweep_end_ns": 18446744073709551615}], )" + sphere +
           "}",
       "18446744073709551615 is outside 0 to 9223372036854775807"},
      {R"({"sweeps": [{"sweep_begin_ns": 9, "sweep_end_ns": 1}], )" + sphere + "}",
       "must begin, not before 0, before it ends"},
      {R"({"sweeps": [{"sweep_begin_ns": 1, "sweep_end_ns": 9}], "sphere": {"centre_planned_mm": [650, 0, 80], "diameter_mm": 1e9}})",
       "diameter_mm: 1000000000 is outside 5 to 500"},
      {R"({"sweeps": []})", "at least one sweep"},
  };
  for (const auto& [text, what] : sweeps) {
    try {
      ParseSweepsJson(text, "s.json");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
  const std::string pose = R"("X_BaseFlange": {"xyz_mm": [700, 0, 600], "abc_deg": [0, 90, 0]})";
  const auto views = [&](const std::string& board, const std::string& image, const std::string& p) {
    return R"({"board": )" + board + R"(, "views": [{"image": ")" + image + R"(", )" + p + "}]}";
  };
  const std::string board = R"({"inner_cols": 11, "inner_rows": 8, "square_mm": 15})";
  EXPECT_EQ(ParseViewsJson(views(board, "view_00.png", pose), "v.json").images.size(), 1u);
  const std::vector<std::pair<std::string, std::string>> bad_views = {
      {views(R"({"inner_cols": 1e20, "inner_rows": 8, "square_mm": 15})", "v.png", pose),
       "inner_cols: expected an integer"},
      {views(R"({"inner_cols": 11, "inner_rows": 800, "square_mm": 15})", "v.png", pose),
       "inner_rows: 800 is outside 3 to 100"},
      {views(board, "../../etc/passwd", pose), "is not a file name in the folder"},
      {views(board, "v.png",
             R"("X_BaseFlange": {"xyz_mm": [1e30, 0, 600], "abc_deg": [0, 90, 0]})"),
       "not within 10000 mm"},
  };
  for (const auto& [text, what] : bad_views) {
    try {
      ParseViewsJson(text, "v.json");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace binpick::control

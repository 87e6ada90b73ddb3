// Files are written whole or not at all, and the files of one run appear together or not at all
// (hw/files.hpp).
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>

namespace binpick::hw {
namespace {

class Files : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("binpick_files_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Read(const std::filesystem::path& f) {
    std::ifstream in(f, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  int Entries(const std::filesystem::path& d) {
    int n = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(d)) ++n;
    return n;
  }
  std::filesystem::path dir_;
};

TEST_F(Files, AFullDeviceIsAnErrorNamingTheFileNotAWrite) {
  // Linux always has /dev/full (Debian 12 is the project's platform): its absence is a failure.
  ASSERT_TRUE(std::filesystem::exists("/dev/full"));
  try {
    WriteFileWhole("/dev/full", std::string(100000, 'x'));
    ADD_FAILURE() << "a write to /dev/full succeeded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot write /dev/full"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(WriteFileWhole("/dev/null", "x"));
}

TEST_F(Files, AWriteReplacesTheFileWholeAndLeavesNoTemporaryFile) {
  WriteFileWhole(dir_ / "a.txt", "first");
  WriteFileWhole(dir_ / "a.txt", "second");
  EXPECT_EQ(Read(dir_ / "a.txt"), "second");
  EXPECT_EQ(Entries(dir_), 1);
  EXPECT_THROW(WriteFileWhole(dir_ / "no_such_folder" / "a.txt", "x"), Error);
}

TEST_F(Files, AReaderRefusesWhatIsNotARegularFileAndWhatIsTooLarge) {
  WriteFileWhole(dir_ / "big", std::string(1000, 'x'));
  EXPECT_EQ(ReadRegularFile(dir_ / "big", 1000).size(), 1000u);
  try {
    ReadRegularFile(dir_ / "big", 999);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("has 1000 bytes, more than the 999"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ReadRegularFile(dir_, 10), Error);
  EXPECT_THROW(ReadRegularFile(dir_ / "missing", 10), Error);
}

TEST_F(Files, ARunsFilesAppearTogetherAtCommitAndAFailedRunLeavesNoneOfThemNorTheEarlierOnes) {
  WriteFileWhole(dir_ / "a.json", "old");
  WriteFileWhole(dir_ / "b.png", "old");
  WriteFileWhole(dir_ / "other.txt", "not ours");
  {
    OutputSet set(dir_, {"a.json", "b.png"});
    EXPECT_FALSE(std::filesystem::exists(dir_ / "a.json"));  // removed before the run
    WriteFileWhole(set.Stage("a.json"), "new");
    EXPECT_FALSE(std::filesystem::exists(dir_ / "a.json"));  // not before Commit
    EXPECT_THROW(set.Stage("c.txt"), Error);                 // not one of its names
    // No Commit: the run failed.
  }
  EXPECT_FALSE(std::filesystem::exists(dir_ / "a.json"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "b.png"));
  EXPECT_EQ(Read(dir_ / "other.txt"), "not ours");
  EXPECT_EQ(Entries(dir_), 1);  // no staging folder left
  {
    OutputSet set(dir_, {"a.json", "b.png"});
    WriteFileWhole(set.Stage("a.json"), "new a");
    WriteFileWhole(set.Stage("b.png"), "new b");
    const std::vector<std::filesystem::path> done = set.Commit();
    EXPECT_EQ(done.size(), 2u);
  }
  EXPECT_EQ(Read(dir_ / "a.json"), "new a");
  EXPECT_EQ(Read(dir_ / "b.png"), "new b");
  EXPECT_EQ(Entries(dir_), 3);
}

TEST_F(Files, AFolderARefusedRunMadeIsRemovedAgain) {
  const std::filesystem::path made = dir_ / "new" / "deeper";
  { OutputSet set(made, {"x"}); }
  EXPECT_FALSE(std::filesystem::exists(made));
  EXPECT_THROW(OutputSet(dir_ / "a" / "b", {"x"}).Stage("y"), Error) << "not one of its names";
  EXPECT_FALSE(std::filesystem::exists(dir_ / "a" / "b"));
  WriteFileWhole(dir_ / "file", "x");
  EXPECT_THROW(OutputSet(dir_ / "file", {"x"}), Error);  // a file where the folder should be
}

}  // namespace
}  // namespace binpick::hw

// The one way binpick writes and reads its files.
//
// Writing: every file goes through WriteFileWhole, which writes a temporary file beside the
// target, checks every write, the sync and the close, and renames it over the target - a file is
// there whole or not at all. A target that exists and is not a regular file (/dev/null, a FIFO)
// is written directly, every byte checked (/dev/full fails). A run that writes several files
// stages them in an OutputSet: what an earlier run left of them is removed first, and they all
// appear together at Commit - a run that fails leaves none of them.
//
// Reading: ReadRegularFile refuses what is not a regular file (a FIFO would block, a directory
// is not data) and a file larger than the caller's limit, before reading a byte.
//
// Failures throw binpick::Error naming the file and why.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace binpick::hw {

void WriteFileWhole(const std::filesystem::path& file, std::string_view bytes);

/// The whole of a regular file of at most `max_bytes`.
std::string ReadRegularFile(const std::filesystem::path& file, std::uintmax_t max_bytes);

/// The files one run writes into a folder.
class OutputSet {
 public:
  /// Creates `folder` if needed and removes what an earlier run left there of `names` (every
  /// file this run may write, the optional ones too: an old one would pass for this run's).
  /// Throws when the folder cannot be made or written.
  OutputSet(std::filesystem::path folder, std::vector<std::string> names);
  /// Without Commit: removes everything staged (the run failed; none of its files appear), and
  /// the folder itself when this set made it and it is empty.
  ~OutputSet();
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;

  /// Where to write `name` (one of the names) now: a file in a staging folder beside the
  /// outputs, written with any writer (WriteFileWhole, hw::WritePng ...).
  std::filesystem::path Stage(const std::string& name);
  /// Moves every staged file into the folder; returns their final paths in staging order.
  std::vector<std::filesystem::path> Commit();
  /// The final path of `name`.
  std::filesystem::path Final(const std::string& name) const { return folder_ / name; }
  const std::filesystem::path& Folder() const { return folder_; }

 private:
  std::filesystem::path folder_;
  std::filesystem::path staging_;
  std::vector<std::string> names_;
  std::vector<std::string> staged_;
  bool committed_ = false;
  bool created_ = false;
};

}  // namespace binpick::hw

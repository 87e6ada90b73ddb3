#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <system_error>

#include <unistd.h>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>

namespace binpick::hw {

namespace {

// Writes `bytes` to `f`, flushed to the disk; false with errno's reason in `why`.
bool WriteAll(std::FILE* f, std::string_view bytes, std::string* why) {
  errno = 0;
  if (std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size() || std::fflush(f) != 0) {
    *why = errno ? std::strerror(errno) : "short write";
    return false;
  }
  return true;
}

}  // namespace

void WriteFileWhole(const std::filesystem::path& file, std::string_view bytes) {
  std::error_code status_error;
  const std::filesystem::file_status st = std::filesystem::status(file, status_error);
  if (std::filesystem::exists(st) && !std::filesystem::is_regular_file(st)) {
    std::FILE* f = std::fopen(file.c_str(), "wb");
    if (!f) throw Error("cannot write " + file.string() + ": " + std::strerror(errno));
    std::string why;
    const bool written = WriteAll(f, bytes, &why);
    const bool closed = std::fclose(f) == 0;
    if (!written || !closed)
      throw Error("cannot write " + file.string() + ": " + (why.empty() ? "close failed" : why));
    return;
  }
  static std::atomic<unsigned> counter{0};
  std::filesystem::path temp = file;
  temp += ".tmp";
  temp += std::to_string(::getpid());
  temp += "-";
  temp += std::to_string(counter++);
  std::FILE* f = std::fopen(temp.c_str(), "wb");
  if (!f) throw Error("cannot write " + file.string() + ": " + std::strerror(errno));
  std::string why;
  bool written = WriteAll(f, bytes, &why);
  if (written && ::fsync(::fileno(f)) != 0) {
    why = std::strerror(errno);
    written = false;
  }
  errno = 0;
  const bool closed = std::fclose(f) == 0;
  if (written && !closed) why = errno ? std::strerror(errno) : "close failed";
  if (!written || !closed) {
    std::error_code ignored;
    std::filesystem::remove(temp, ignored);
    throw Error("cannot write " + file.string() + ": " + why);
  }
  std::error_code e;
  std::filesystem::rename(temp, file, e);
  if (e) {
    std::error_code ignored;
    std::filesystem::remove(temp, ignored);
    throw Error("cannot write " + file.string() + ": " + e.message());
  }
}

std::string ReadRegularFile(const std::filesystem::path& file, std::uintmax_t max_bytes) {
  std::error_code e;
  const std::filesystem::file_status st = std::filesystem::status(file, e);
  if (e || !std::filesystem::exists(st))
    throw Error("cannot open " + file.string() + ": no such file");
  if (!std::filesystem::is_regular_file(st)) {
    const char* kind = std::filesystem::is_directory(st) ? "a directory"
                       : std::filesystem::is_fifo(st)    ? "a FIFO (a pipe)"
                       : std::filesystem::is_socket(st)  ? "a socket"
                                                         : "a device";
    throw Error(file.string() + " is " + kind + ", not a regular file");
  }
  const std::uintmax_t size = std::filesystem::file_size(file, e);
  if (e) throw Error("cannot read " + file.string() + ": " + e.message());
  if (size > max_bytes)
    throw Error(file.string() + " has " + std::to_string(size) + " bytes, more than the " +
                std::to_string(max_bytes) + " such a file can have");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("cannot open " + file.string() + ": " + std::strerror(errno));
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size)
    throw Error("cannot read " + file.string() + ": it changed while it was read");
  return bytes;
}

OutputSet::OutputSet(std::filesystem::path folder, std::vector<std::string> names)
    : folder_(std::move(folder)), names_(std::move(names)) {
  std::error_code e;
  created_ = std::filesystem::create_directories(folder_, e);
  if (e) throw Error("cannot make the output folder " + folder_.string() + ": " + e.message());
  if (!std::filesystem::is_directory(folder_, e))
    throw Error("the output folder " + folder_.string() + " is not a directory");
  for (const std::string& name : names_) {
    std::filesystem::remove(folder_ / name, e);
    if (e)
      throw Error("cannot remove the earlier " + (folder_ / name).string() + ": " + e.message());
  }
  static std::atomic<unsigned> counter{0};
  staging_ = folder_ /
             (".binpick-staging-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  std::filesystem::remove_all(staging_, e);
  if (!std::filesystem::create_directory(staging_, e) || e)
    throw Error("cannot write to the output folder " + folder_.string() + ": " +
                (e ? e.message() : std::string("the staging folder exists")));
}

OutputSet::~OutputSet() {
  std::error_code ignored;
  std::filesystem::remove_all(staging_, ignored);
  // A folder this run made and filled with nothing goes too: a refusal leaves no trace.
  if (created_ && !committed_ && std::filesystem::is_empty(folder_, ignored))
    std::filesystem::remove(folder_, ignored);
}

std::filesystem::path OutputSet::Stage(const std::string& name) {
  if (committed_) throw Error("internal: " + name + " staged after its outputs were committed");
  if (std::find(names_.begin(), names_.end(), name) == names_.end())
    throw Error("internal: " + name + " is not one of the outputs named for " + folder_.string());
  if (std::find(staged_.begin(), staged_.end(), name) == staged_.end()) staged_.push_back(name);
  return staging_ / name;
}

std::vector<std::filesystem::path> OutputSet::Commit() {
  std::vector<std::filesystem::path> done;
  for (const std::string& name : staged_) {
    std::error_code e;
    if (!std::filesystem::exists(staging_ / name, e)) continue;  // staged, never written
    std::filesystem::rename(staging_ / name, folder_ / name, e);
    if (e) {
      // What was already moved goes again: none or all.
      for (const std::filesystem::path& p : done) std::filesystem::remove(p, e);
      throw Error("cannot move " + name + " into " + folder_.string() + ": " + e.message());
    }
    done.push_back(folder_ / name);
  }
  committed_ = true;
  return done;
}

}  // namespace binpick::hw

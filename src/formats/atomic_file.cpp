#include "rasr/formats/atomic_file.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <system_error>
#include <vector>

#include "rasr/error.hpp"

namespace rasr::formats {
namespace fs = std::filesystem;
namespace {

// The process umask, read without changing it (umask(2) can only set it, racing other threads).
mode_t current_umask() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("Umask:", 0) == 0) return static_cast<mode_t>(std::strtoul(line.c_str() + 6, nullptr, 8));
  }
  return 022;
}

// The mode the target will have: an existing file's, or what open(O_CREAT, 0666) would give.
mode_t final_mode(const fs::path& target) {
  struct stat st {};
  if (::stat(target.c_str(), &st) == 0 && S_ISREG(st.st_mode)) return st.st_mode & 07777;
  static const mode_t mask = current_umask();
  return 0666 & ~mask;
}

}  // namespace

void sync_directory(const fs::path& dir) {
  const fs::path d = dir.empty() ? fs::path(".") : dir;
  const int fd = ::open(d.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw IoError(d, errno, "cannot open folder to sync it");
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  // Some file systems cannot sync folders (EINVAL); the rename itself has still happened.
  if (rc != 0 && err != EINVAL) throw IoError(d, err, "cannot sync folder");
}

AtomicFile::AtomicFile(fs::path target) : target_(std::move(target)) {
  std::error_code ec;
  if (target_.has_parent_path()) fs::create_directories(target_.parent_path(), ec);
  if (ec) throw IoError(target_.parent_path(), ec.value(), "cannot create directory");
  // The temporary lives beside the target so that rename() stays on one file system.
  temporary_ = target_.parent_path() / ("." + target_.filename().string() + ".tmp.XXXXXX");
  std::vector<char> name(temporary_.native().begin(), temporary_.native().end());
  name.push_back('\0');
  const int fd = ::mkostemp(name.data(), O_CLOEXEC);
  if (fd < 0) throw IoError(target_, errno, "cannot create a temporary file beside it");
  temporary_ = name.data();
  if (::fchmod(fd, final_mode(target_)) != 0 || !(file_ = ::fdopen(fd, "wb"))) {
    const int err = errno;
    ::close(fd);
    fs::remove(temporary_, ec);
    throw IoError(temporary_, err, "cannot open for writing");
  }
  std::setvbuf(file_, nullptr, _IOFBF, std::size_t{1} << 20);
}

AtomicFile::~AtomicFile() {
  if (file_) std::fclose(file_);
  if (!committed_) {
    std::error_code ec;
    fs::remove(temporary_, ec);
  }
}

void AtomicFile::write(const char* data, std::size_t size) {
  if (!file_) throw Error(fmt::format("{}: write after commit", target_.string()));
  if (size && std::fwrite(data, 1, size, file_) != size) {
    throw IoError(temporary_, errno, "write failed");
  }
}

void AtomicFile::write(std::string_view bytes) { write(bytes.data(), bytes.size()); }

void AtomicFile::commit() {
  if (!file_) throw Error(fmt::format("{}: committed twice", target_.string()));
  // The data must be on disk before the rename makes it the target.
  const bool flushed = std::fflush(file_) == 0 && !std::ferror(file_) && ::fsync(::fileno(file_)) == 0;
  const int err = errno;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!flushed || !closed) throw IoError(temporary_, err, "write failed");
  std::error_code ec;
  fs::rename(temporary_, target_, ec);
  if (ec) throw IoError(target_, ec.value(), "cannot rename from " + temporary_.string());
  committed_ = true;
  sync_directory(target_.parent_path());
}

void write_file_atomically(const fs::path& target, std::string_view bytes) {
  AtomicFile file(target);
  file.write(bytes);
  file.commit();
}

}  // namespace rasr::formats

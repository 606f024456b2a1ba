#include "rasr/formats/input_file.hpp"
#include "rasr/formats/file_identity.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <utility>
#include <cerrno>
#include <fmt/format.h>

namespace rasr::formats {
namespace {

const char* what_it_is(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a named pipe (FIFO)";
  if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a plain file";
}

// An open descriptor of a regular file, blocking mode restored; throws as documented.
int open_regular(const std::filesystem::path& path, ErrorKind kind, std::uint64_t& size) {
  // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) throw IoError(path, errno, "cannot open for reading");
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int e = errno;
    ::close(fd);
    throw IoError(path, e, "cannot stat");
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw_error(kind, fmt::format("{}: {}, not a regular file", path.string(), what_it_is(st.st_mode)));
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags < 0 || ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) != 0) {
    const int e = errno;
    ::close(fd);
    throw IoError(path, e, "cannot open for reading");
  }
  size = static_cast<std::uint64_t>(st.st_size);
  return fd;
}

}  // namespace

void throw_error(ErrorKind kind, const std::string& what) {
  switch (kind) {
    case ErrorKind::invalid_argument: throw InvalidArgument(what);
    case ErrorKind::invalid_input: throw InputError(what);
    case ErrorKind::config: throw ConfigError(what);
    case ErrorKind::format: throw FormatError(what);
    default: throw Error(what);
  }
}

std::uint64_t require_regular_file(const std::filesystem::path& path, ErrorKind kind) {
  std::uint64_t size = 0;
  ::close(open_regular(path, kind, size));
  return size;
}

std::FILE* open_input_file(const std::filesystem::path& path, ErrorKind kind, std::uint64_t* size) {
  std::uint64_t bytes = 0;
  const int fd = open_regular(path, kind, bytes);
  std::FILE* file = ::fdopen(fd, "rb");
  if (!file) {
    const int e = errno;
    ::close(fd);
    throw IoError(path, e, "cannot open for reading");
  }
  if (size) *size = bytes;
  return file;
}

std::string read_input_file(const std::filesystem::path& path, std::uint64_t max_bytes, ErrorKind kind) {
  std::uint64_t size = 0;
  const int fd = open_regular(path, kind, size);
  if (size > max_bytes) {
    ::close(fd);
    throw_error(kind, fmt::format("{}: {} bytes, more than the {} this file may hold", path.string(), size, max_bytes));
  }
  // Read to the end, not to the size fstat gave: a file still growing is read as it ends up,
  // up to one byte past the limit, which tells it was exceeded.
  std::string text(static_cast<std::size_t>(size) + 1, '\0');
  std::size_t done = 0;
  for (;;) {
    if (done == text.size()) {
      if (done > max_bytes) {
        ::close(fd);
        throw_error(kind, fmt::format("{}: more than the {} bytes this file may hold", path.string(), max_bytes));
      }
      text.resize(static_cast<std::size_t>(std::min<std::uint64_t>(max_bytes + 1, 2 * text.size())));
    }
    const ssize_t n = ::read(fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd);
      throw IoError(path, e, "read failed");
    }
    if (n == 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  text.resize(done);
  return text;
}

FileIdentity::FileIdentity(std::FILE* file, std::string name) : file_(file), name_(std::move(name)) {
  if (fstat(fileno(file_), &opened_) != 0) throw IoError(name_, errno, "cannot stat");
}

void FileIdentity::require_unchanged() const {
  struct stat now {};
  if (fstat(fileno(file_), &now) != 0) throw IoError(name_, errno, "cannot stat");
  if (now.st_size != opened_.st_size || now.st_mtim.tv_sec != opened_.st_mtim.tv_sec ||
      now.st_mtim.tv_nsec != opened_.st_mtim.tv_nsec || now.st_ino != opened_.st_ino || now.st_dev != opened_.st_dev) {
    throw FormatError(fmt::format("{}: the file changed while it was being read ({} bytes when opened, {} now): "
                                  "load it again once it is complete",
                                  name_, static_cast<long long>(opened_.st_size), static_cast<long long>(now.st_size)));
  }
}

}  // namespace rasr::formats

#include "rasr/io/line_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>

#include "rasr/error.hpp"

namespace rasr::io {

LineFile::LineFile(const std::filesystem::path& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw IoError(path, errno, "cannot open for writing");
}

LineFile::~LineFile() {
  if (fd_ >= 0) ::close(fd_);
}

void LineFile::append(const std::string& line) {
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw IoError(path_, errno, "write failed");
    done += static_cast<std::size_t>(n);
  }
}

}  // namespace rasr::io

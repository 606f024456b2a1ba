#include "rasr/io/atomic_file.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>

#include "rasr/error.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

AtomicFile::AtomicFile(fs::path target) : target_(std::move(target)) {
  std::error_code ec;
  if (target_.has_parent_path()) fs::create_directories(target_.parent_path(), ec);
  if (ec) throw Error(fmt::format("{}: cannot create directory: {}", target_.parent_path().string(), ec.message()));
  // The temporary lives beside the target so that rename() stays on one file system.
  temporary_ = target_;
  temporary_ += fmt::format(".tmp.{}", static_cast<long>(::getpid()));
  file_ = std::fopen(temporary_.c_str(), "wb");
  if (!file_) throw Error(fmt::format("{}: cannot open for writing: {}", temporary_.string(), std::strerror(errno)));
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
    throw Error(fmt::format("{}: write failed: {}", temporary_.string(), std::strerror(errno)));
  }
}

void AtomicFile::write(std::string_view bytes) { write(bytes.data(), bytes.size()); }

void AtomicFile::commit() {
  if (!file_) throw Error(fmt::format("{}: committed twice", target_.string()));
  const bool flushed = std::fflush(file_) == 0 && !std::ferror(file_);
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!flushed || !closed) throw Error(fmt::format("{}: write failed: {}", temporary_.string(), std::strerror(errno)));
  std::error_code ec;
  fs::rename(temporary_, target_, ec);
  if (ec) throw Error(fmt::format("{}: cannot rename from {}: {}", target_.string(), temporary_.string(), ec.message()));
  committed_ = true;
}

void write_file_atomically(const fs::path& target, std::string_view bytes) {
  AtomicFile file(target);
  file.write(bytes);
  file.commit();
}

}  // namespace rasr::io

#pragma once
// Output files that appear complete or not at all: data goes to a temporary name beside the
// target and is renamed over it by commit(). An AtomicFile destroyed without commit() removes
// its temporary, so a failed run never leaves a partial result (or clobbers an older one).
#include <cstdio>
#include <filesystem>
#include <string_view>

namespace rasr::io {

class AtomicFile {
 public:
  // Creates the parent directory if needed. Throws rasr::Error naming the path on failure.
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Buffered writes; errors are reported at commit() (and by write() when the disk is full).
  void write(std::string_view bytes);
  void write(const char* data, std::size_t size);
  std::FILE* stream() noexcept { return file_; }

  // Flushes, closes and renames onto the target. Throws rasr::Error naming the file on failure.
  void commit();

  const std::filesystem::path& target() const noexcept { return target_; }
  const std::filesystem::path& temporary() const noexcept { return temporary_; }

 private:
  std::filesystem::path target_;
  std::filesystem::path temporary_;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

// Writes `bytes` to `target` atomically.
void write_file_atomically(const std::filesystem::path& target, std::string_view bytes);

}  // namespace rasr::io

#pragma once
// Output files that appear complete or not at all: data goes to a temporary name beside the
// target and is renamed over it by commit(). An AtomicFile destroyed without commit() removes
// its temporary, so a failed run never leaves a partial result (or clobbers an older one).
//
// The temporary is made by mkstemp in the target's folder (".<name>.tmp.XXXXXX"): unique, so two
// writers to one path (threads or processes) never share it, and created exclusively, so a
// symlink planted at that name is never followed. It gets the final file's mode (an existing
// target's, else 0666 less the umask). commit() fsyncs the file before the rename and the folder
// after it, so after a crash the target holds the old or the new contents, never a mix.
#include <cstdio>
#include <filesystem>
#include <string_view>

namespace rasr::formats {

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

  // Flushes, fsyncs, closes and renames onto the target, then fsyncs the folder. Throws
  // rasr::Error naming the file on failure (the temporary is then removed).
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

// fsync of a folder, so that a rename or a new entry in it survives a crash. Throws rasr::Error.
void sync_directory(const std::filesystem::path& dir);

}  // namespace rasr::formats

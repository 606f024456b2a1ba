#pragma once
// A file of JSON lines that grows one whole line at a time (one write(2) each, O_APPEND), so a
// reader never sees half a line and memory does not grow with the run (rasr-run's --out,
// rasr-follow's lines). Replaces any file of that name when opened; unlike the other writers it is
// not renamed into place, since readers follow it while it grows. Throws rasr::IoError naming the
// file when it cannot be opened or written.
#include <filesystem>
#include <string>

#include "rasr/export.hpp"  // exported from librasr_navigator.so: rasr::LineFile is this class

namespace rasr::io {

class RASR_API LineFile {
 public:
  explicit LineFile(const std::filesystem::path& path);
  ~LineFile();
  LineFile(const LineFile&) = delete;
  LineFile& operator=(const LineFile&) = delete;
  void append(const std::string& line);

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

}  // namespace rasr::io

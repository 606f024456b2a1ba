#pragma once
// One-entry zip archives written byte for byte as the reference packager writes them: Python's
// zipfile, ZipFile(path, "w", ZIP_DEFLATED).writestr(info, data) with
// info = ZipInfo(name, date_time=(2026, 6, 13, 3, 9, 54)), create_system 3 and
// external_attr 0o100644 << 16. The release checks reproduction by the archive's SHA-256, so
// every byte counts: raw deflate from zlib at its default level, no data descriptor, version
// 2.0, and zip64 records exactly where zipfile writes them. The entry is deflated as it is
// written (streaming), and the archive appears under its name only on commit().
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

namespace rasr::formats {

// Python's zipfile.ZIP64_LIMIT, (1 << 31) - 1; zip64 records start above it.
constexpr std::uint64_t kZipfileZip64Limit = (std::uint64_t{1} << 31) - 1;

class ZipEntryWriter {
 public:
  // Creates a temporary beside `zip_path` (see AtomicFile). `zip64_limit` exists for tests,
  // which compare the zip64 layout against zipfile with its ZIP64_LIMIT lowered the same way.
  ZipEntryWriter(std::filesystem::path zip_path, std::string entry_name,
                 std::uint64_t zip64_limit = kZipfileZip64Limit);
  ~ZipEntryWriter();
  ZipEntryWriter(const ZipEntryWriter&) = delete;
  ZipEntryWriter& operator=(const ZipEntryWriter&) = delete;

  // Appends the entry's next bytes (any chunking gives the same archive).
  void write(std::string_view bytes);
  // Finishes the entry, writes the central directory and renames the archive into place.
  // Throws rasr::Error naming the archive on failure.
  void commit();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// Writes a zip archive at `zip_path` (atomically) holding `file` under `entry_name`, as
// ZipEntryWriter does.
void write_single_file_zip(const std::filesystem::path& zip_path, const std::filesystem::path& file,
                           const std::string& entry_name);

}  // namespace rasr::formats

#pragma once
// Shared by the fuzz targets: a per-process scratch file for the readers that take a path, and
// the rule every target enforces: a rasr::Error is the only acceptable failure; anything else
// (another exception, a crash, a sanitizer report) is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "rasr/error.hpp"

namespace rasr::fuzz {

// A folder of this process's scratch files: $RASR_FUZZ_TMP, else /dev/shm (fast), else the
// system temporary folder.
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path base;
    if (const char* env = std::getenv("RASR_FUZZ_TMP")) base = env;
    else if (std::filesystem::is_directory("/dev/shm")) base = "/dev/shm";
    else base = std::filesystem::temp_directory_path();
    auto d = base / ("rasr_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

// Writes the input to scratch_dir()/name and returns that path.
inline std::filesystem::path scratch_file(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const auto path = scratch_dir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

// Runs `body`; a rasr::Error is the expected outcome for bad input, so it is swallowed.
template <class F>
void expect_rasr_errors_only(F&& body) {
  try {
    body();
  } catch (const rasr::Error&) {
  }
}

}  // namespace rasr::fuzz

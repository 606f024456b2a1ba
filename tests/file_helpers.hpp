#pragma once
// Whole-file reads and writes for the tests (byte-exact: binary mode, no line-end translation).
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace rasr_test {

inline std::string read(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Creates the parent folders first.
inline void write(const std::filesystem::path& p, const std::string& text) {
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

}  // namespace rasr_test

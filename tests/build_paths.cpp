// The build's paths behind build_paths.hpp (the only test file compiled with them).
#include "build_paths.hpp"

namespace rasr::test {

const std::string& data_dir() {
  static const std::string dir = RASR_PATH_TEST_DATA;
  return dir;
}

const std::string& bin_dir() {
  static const std::string dir = RASR_PATH_BIN_DIR;
  return dir;
}

const std::string& source_dir() {
  static const std::string dir = RASR_PATH_SOURCE_DIR;
  return dir;
}

}  // namespace rasr::test

// rasr/version.hpp: the macros agree with each other and with CMake's project version, and
// rasr::version() reports them with the commit.
#include <catch2/catch.hpp>

#include <string>

#include "rasr/version.hpp"

TEST_CASE("version: macros, CMake's project version and rasr::version() agree") {
  const std::string parts = std::to_string(RASR_VERSION_MAJOR) + "." + std::to_string(RASR_VERSION_MINOR) + "." +
                            std::to_string(RASR_VERSION_PATCH);
  CHECK(parts == RASR_VERSION_STRING);
  CHECK(std::string(RASR_PROJECT_VERSION) == RASR_VERSION_STRING);
  CHECK(RASR_VERSION_NUMBER == RASR_VERSION_MAJOR * 10000 + RASR_VERSION_MINOR * 100 + RASR_VERSION_PATCH);
  const std::string full = rasr::version();
  CHECK(full == std::string(RASR_VERSION_STRING) + " (git " + rasr::git_commit() + ")");
  const std::string commit = rasr::git_commit();
  // 12 hex digits in a checkout (the tests run from one), else "unknown".
  CHECK((commit == "unknown" || (commit.size() == 12 && commit.find_first_not_of("0123456789abcdef") == std::string::npos)));
}

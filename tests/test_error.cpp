// rasr::Error: one kind per class, IoError's parts, the boundary translation's kinds, and the
// message rule (no "rasr" prefix in library messages).
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <new>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/io/csv.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using rasr::ErrorKind;

namespace {

template <class E>
ErrorKind kind_of(const E& thrown) {
  try {
    throw thrown;
  } catch (const rasr::Error& e) {  // caught as the base: kind() needs no cast
    return e.kind();
  }
}

ErrorKind translated_kind(const std::exception_ptr& thrown) {
  try {
    try {
      std::rethrow_exception(thrown);
    } catch (...) {
      rasr::rethrow_as_error("image::resize: 1x1 to 9x9");
    }
  } catch (const rasr::Error& e) {
    return e.kind();
  }
}

}  // namespace

TEST_CASE("error: every class has its own kind, name and class name") {
  CHECK(kind_of(rasr::Error("x")) == ErrorKind::internal);
  CHECK(kind_of(rasr::InvalidArgument("x")) == ErrorKind::invalid_argument);
  CHECK(kind_of(rasr::InputError("x")) == ErrorKind::invalid_input);
  CHECK(kind_of(rasr::ConfigError("x")) == ErrorKind::config);
  CHECK(kind_of(rasr::FormatError("x")) == ErrorKind::format);
  CHECK(kind_of(rasr::IoError("a.csv", ENOENT, "cannot open")) == ErrorKind::io);
  CHECK(kind_of(rasr::DependencyError("x")) == ErrorKind::dependency);

  const std::vector<std::pair<ErrorKind, std::pair<std::string, std::string>>> names = {
      {ErrorKind::internal, {"internal", "Error"}},
      {ErrorKind::invalid_argument, {"invalid_argument", "InvalidArgument"}},
      {ErrorKind::invalid_input, {"invalid_input", "InputError"}},
      {ErrorKind::config, {"config", "ConfigError"}},
      {ErrorKind::format, {"format", "FormatError"}},
      {ErrorKind::io, {"io", "IoError"}},
      {ErrorKind::dependency, {"dependency", "DependencyError"}}};
  for (const auto& [kind, name] : names) {
    CHECK(rasr::to_string(kind) == name.first);
    CHECK(rasr::class_name(kind) == name.second);
  }
}

TEST_CASE("error: IoError carries the path and errno, and its message names both") {
  const rasr::IoError e(fs::path("out") / "table.csv", EACCES, "cannot open for writing");
  CHECK(e.path() == fs::path("out") / "table.csv");
  CHECK(e.error_number() == EACCES);
  CHECK(std::string(e.what()) ==
        (fs::path("out") / "table.csv").string() + ": cannot open for writing: " + std::generic_category().message(EACCES));
  const rasr::IoError copy = e;  // exceptions are copied when thrown and caught: the parts stay
  CHECK(copy.path() == e.path());
  CHECK(copy.error_number() == EACCES);
}

TEST_CASE("error: the library's file failures are IoErrors with the path and errno") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_error_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto io_error = [](auto&& call) -> rasr::IoError {
    try {
      call();
    } catch (const rasr::IoError& e) {
      return e;
    }
    FAIL("no IoError");
    throw;
  };
  const fs::path absent = dir / "absent.csv";
  const rasr::IoError open = io_error([&] { rasr::io::CsvReader reader(absent); });
  CHECK(open.path() == absent);
  CHECK(open.error_number() == ENOENT);
  CHECK(open.kind() == ErrorKind::io);
  CHECK(std::string(open.what()) == absent.string() + ": cannot open for reading: " + std::generic_category().message(ENOENT));
  // A folder where the output's folder should be: the temporary beside it cannot be created.
  std::ofstream(dir / "file") << "x";
  const rasr::IoError write = io_error([&] { rasr::formats::AtomicFile out(dir / "file" / "out.csv"); });
  CHECK(write.path() == dir / "file");
  CHECK(write.error_number() != 0);
  CHECK_THAT(write.what(), Catch::StartsWith((dir / "file").string() + ": cannot create directory: "));
  fs::remove_all(dir);
}

TEST_CASE("error: the boundary translation gives rasr errors their own kind and the rest dependency") {
  CHECK(translated_kind(std::make_exception_ptr(rasr::InputError("a.png: bad"))) == ErrorKind::invalid_input);
  CHECK(translated_kind(std::make_exception_ptr(rasr::IoError("a", EIO, "read failed"))) == ErrorKind::io);
  CHECK(translated_kind(std::make_exception_ptr(std::bad_alloc())) == ErrorKind::dependency);
  CHECK(translated_kind(std::make_exception_ptr(std::length_error("vector"))) == ErrorKind::dependency);
  CHECK(translated_kind(std::make_exception_ptr(42)) == ErrorKind::dependency);
}

// The rule of error.hpp: a library message starts with its file or with the function named from
// inside namespace rasr, never with "rasr: " or "rasr::" (the tools add "rasr-<tool>: error: ").
// Read from the sources, so a new message that breaks it fails here.
TEST_CASE("error: no library message starts with a rasr prefix") {
  const std::regex prefixed(
      R"re((throw\s+\w+\(|rethrow_as_error\(|at_boundary\()\s*(fmt::format\(\s*|std::string\(\s*)?"rasr(: |::))re");
  std::vector<std::string> offenders;
  std::size_t files = 0;
  for (const char* dir : {"src", "include/rasr"}) {
    for (const auto& entry : fs::recursive_directory_iterator(fs::path(RASR_SOURCE_DIR) / dir)) {
      const auto ext = entry.path().extension();
      if (ext != ".cpp" && ext != ".hpp") continue;
      ++files;
      std::ifstream in(entry.path());
      std::string line;
      for (int number = 1; std::getline(in, line); ++number)
        if (std::regex_search(line, prefixed)) offenders.push_back(entry.path().string() + ":" + std::to_string(number));
    }
  }
  CHECK(files > 50);  // the scan found the sources
  CHECK(offenders == std::vector<std::string>{});
  // The pattern itself catches each form it forbids.
  CHECK(std::regex_search(R"(throw InputError("rasr: cannot list " + p);)", prefixed));
  CHECK(std::regex_search(R"(throw InvalidArgument(fmt::format("rasr::io::run_heads: {}", n));)", prefixed));
  CHECK(std::regex_search(R"(rethrow_as_error("rasr::Navigator");)", prefixed));
  CHECK_FALSE(std::regex_search(R"(throw InvalidArgument("io::run_heads: no heads given");)", prefixed));
}

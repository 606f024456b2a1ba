#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "rasr/io/output_file.hpp"
#include "build_paths.hpp"
#include "file_helpers.hpp"

namespace fs = std::filesystem;

using rasr_test::read;

TEST_CASE("output_file: bytes and JSON land whole, in place of the old file") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_output_file_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  rasr::io::write_file(dir / "sub" / "a.bin", std::string("x\0y\r\n", 5));
  CHECK(read(dir / "sub" / "a.bin") == std::string("x\0y\r\n", 5));
  rasr::io::write_json_file(dir / "a.json", nlohmann::json{{"b", 1}, {"a", {1.5, "t"}}});
  CHECK(read(dir / "a.json") == "{\n  \"a\": [\n    1.5,\n    \"t\"\n  ],\n  \"b\": 1\n}\n");
  rasr::io::write_file(dir / "a.json", "new");
  CHECK(read(dir / "a.json") == "new");
  // No temporary is left beside the targets.
  std::size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) entries += e.path().filename().string().front() == '.';
  CHECK(entries == 0);
  // A folder in the way: the error names the file, and nothing else is touched.
  fs::create_directories(dir / "taken.json");
  CHECK_THROWS_WITH(rasr::io::write_file(dir / "taken.json", "x"), Catch::Contains("taken.json"));
  fs::remove_all(dir);
}

// The rule of DEVELOPERS.md: every file rasr writes goes through io's writers (or formats' model
// files); no other component, tool or binding opens a file for writing itself. Read from the
// sources, so a new writer elsewhere fails here.
TEST_CASE("output_file: no file outside io and formats writes a file itself") {
  const std::regex writes(
      R"re(\bAtomicFile\b|\bofstream\b|\bfopen\s*\(|\bwrite_file_atomically\s*\(|\bformats::write_npy\w*\s*\(|\bimwrite\s*\(|O_WRONLY|O_RDWR|O_CREAT)re");
  // The regex only where one of its words could be: std::regex is slow over the whole tree.
  auto forbidden = [&](const std::string& code) {
    bool candidate = false;
    for (const char* word : {"File", "file", "stream", "fopen", "npy", "imwrite", "O_"})
      candidate = candidate || code.find(word) != std::string::npos;
    return candidate && std::regex_search(code, writes);
  };
  std::vector<std::string> offenders;
  std::size_t files = 0;
  for (const char* dir : {"src", "tools", "python/src", "include/rasr"}) {
    for (const auto& entry : fs::recursive_directory_iterator(fs::path(RASR_SOURCE_DIR) / dir)) {
      const auto ext = entry.path().extension();
      if (ext != ".cpp" && ext != ".hpp") continue;
      const std::string rel = entry.path().lexically_relative(RASR_SOURCE_DIR).generic_string();
      if (rel.rfind("src/io/", 0) == 0 || rel.rfind("src/formats/", 0) == 0 ||
          rel.rfind("include/rasr/io/", 0) == 0 || rel.rfind("include/rasr/formats/", 0) == 0)
        continue;
      ++files;
      std::ifstream in(entry.path());
      std::string line;
      for (int number = 1; std::getline(in, line); ++number) {
        const auto comment = line.find("//");
        const std::string code = comment == std::string::npos ? line : line.substr(0, comment);
        if (forbidden(code))
          offenders.push_back(rel + ":" + std::to_string(number) + ": " + line);
      }
    }
  }
  CHECK(files > 50);  // the scan found the sources
  CHECK(offenders == std::vector<std::string>{});
  // The pattern catches each way of writing it forbids, and not the io writers' calls.
  for (const char* bad : {"formats::AtomicFile file(out);", "std::ofstream out(path);", "std::FILE* f = std::fopen(p, \"wb\");",
                          "rasr::formats::write_file_atomically(out, json);", "rasr::formats::write_npy(dir / n, a);",
                          "cv::imwrite(p, img);", "::open(p, O_WRONLY | O_CREAT, 0644);"})
    CHECK(forbidden(bad));
  for (const char* fine : {"io::write_file(out, json);", "io::CsvFile file(out);", "rasr::io::write_dump_array(dir, n, a);",
                           "formats::read_npy_float(path);"})
    CHECK_FALSE(forbidden(fine));
}

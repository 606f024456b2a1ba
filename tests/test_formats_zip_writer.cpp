// result.zip as the reference packager writes it (Python zipfile): byte for byte against the
// fixture archive, and against Python's zipfile itself (the oracle) on larger synthetic texts and
// on the zip64 layout (zipfile's ZIP64_LIMIT lowered in both writers).
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "rasr/formats/zip_writer.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {
const fs::path kExpected = fs::path(RASR_TEST_DATA) / "calibration" / "expected";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_zip_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// The offset of the first differing byte, or "equal" (archives are binary: no dumps in the log).
std::string first_difference(const std::string& a, const std::string& b) {
  const std::size_t n = std::min(a.size(), b.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (a[i] != b[i]) return "differ at byte " + std::to_string(i) + " of " + std::to_string(a.size()) + "/" + std::to_string(b.size());
  }
  return a.size() == b.size() ? "equal" : "sizes " + std::to_string(a.size()) + " and " + std::to_string(b.size());
}

// Writes `text` through ZipEntryWriter in pieces of `piece` bytes (0: random sizes).
void write_zip(const fs::path& zip, const std::string& text, std::size_t piece,
               std::uint64_t limit = rasr::formats::kZipfileZip64Limit) {
  rasr::formats::ZipEntryWriter writer(zip, "result.txt", limit);
  std::mt19937 rng(7);
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t n = std::min(text.size() - at, piece ? piece : std::size_t{1} + rng() % 100000);
    writer.write(std::string_view(text).substr(at, n));
    at += n;
  }
  writer.commit();
}

// The reference packager's call, run by Python: writestr of the whole text with the release's
// ZipInfo. `limit` replaces zipfile.ZIP64_LIMIT (zipfile reads the module global at run time).
std::string python_zip(const fs::path& txt, const fs::path& zip, std::uint64_t limit) {
  const std::string script =
      "import sys, zipfile\n"
      "zipfile.ZIP64_LIMIT = int(sys.argv[3])\n"
      "with zipfile.ZipFile(sys.argv[2], 'w', compression=zipfile.ZIP_DEFLATED) as z:\n"
      "    info = zipfile.ZipInfo('result.txt', date_time=(2026, 6, 13, 3, 9, 54))\n"
      "    info.compress_type = zipfile.ZIP_DEFLATED\n"
      "    info.create_system = 3\n"
      "    info.external_attr = 0o100644 << 16\n"
      "    z.writestr(info, open(sys.argv[1], 'rb').read())\n";
  const fs::path py = zip.parent_path() / "oracle.py";
  std::ofstream(py) << script;
  const std::string cmd = std::string(RASR_PYTHON3) + " " + py.string() + " " + txt.string() + " " + zip.string() + " " +
                          std::to_string(limit);
  REQUIRE(std::system(cmd.c_str()) == 0);
  return slurp(zip);
}

// Result-like lines ("%.6f %.6f\n"): headings on the 20-degree grid, distances on the 2.5 m grid,
// some self-pairs, as rasr-calibrate writes them.
std::string synthetic_result(std::size_t lines) {
  std::mt19937_64 rng(2026);
  std::string text;
  text.reserve(lines * 22);
  char line[64];
  for (std::size_t i = 0; i < lines; ++i) {
    if (rng() % 54 == 0) {
      text += "0.000000 0.000000\n";
      continue;
    }
    const int heading = -180 + 20 * static_cast<int>(rng() % 18);
    const double distance = -132.0 + 2.5 * static_cast<double>(rng() % 106);
    std::snprintf(line, sizeof line, "%.6f %.6f\n", static_cast<double>(heading), distance);
    text += line;
  }
  return text;
}
}  // namespace

TEST_CASE("zip writer: the fixture's result.txt gives the reference packager's result.zip") {
  const fs::path dir = fresh_dir("fixture");
  const std::string text = slurp(kExpected / "result.txt");
  const std::string expected = slurp(kExpected / "result.zip");
  REQUIRE(text.size() == 430315);
  rasr::formats::write_single_file_zip(dir / "from_file.zip", kExpected / "result.txt", "result.txt");
  CHECK(first_difference(slurp(dir / "from_file.zip"), expected) == "equal");
  // Streaming in any pieces gives the same bytes (Z_NO_FLUSH throughout, Z_FINISH at the end).
  for (std::size_t piece : {std::size_t{1}, std::size_t{7}, std::size_t{4096}, std::size_t{0}}) {
    CAPTURE(piece);
    write_zip(dir / "pieces.zip", text, piece);
    CHECK(first_difference(slurp(dir / "pieces.zip"), expected) == "equal");
  }
  CHECK_FALSE(fs::exists(dir / "pieces.zip.tmp"));
  fs::remove_all(dir);
}

TEST_CASE("zip writer: a test-set-sized result.txt matches Python's zipfile byte for byte") {
  const fs::path dir = fresh_dir("large");
  // The full test set has 2,773,116 rows.
  const std::string text = synthetic_result(2773116);
  std::ofstream(dir / "result.txt", std::ios::binary) << text;
  write_zip(dir / "rasr.zip", text, std::size_t{1} << 20);
  const std::string expected = python_zip(dir / "result.txt", dir / "python.zip", rasr::formats::kZipfileZip64Limit);
  CHECK(first_difference(slurp(dir / "rasr.zip"), expected) == "equal");
  // An independent reader (Info-ZIP unzip) checks the archive and its CRC.
  CHECK(std::system(("unzip -tq " + (dir / "rasr.zip").string() + " > /dev/null").c_str()) == 0);
  fs::remove_all(dir);
}

TEST_CASE("zip writer: zip64 records where zipfile writes them") {
  const fs::path dir = fresh_dir("zip64");
  const std::string text = synthetic_result(20000);  // ~400 kB, deflates to ~50 kB
  std::ofstream(dir / "result.txt", std::ios::binary) << text;
  // Limits that put the size over it (zip64 local extra), only the 1.05 margin over it (extra, no
  // 0xFFFFFFFF sizes), and the compressed size and directory offset over it (zip64 end records).
  const std::uint64_t size = text.size();
  for (std::uint64_t limit : {size - 1, size + size / 40, std::uint64_t{20000}, std::uint64_t{1000}}) {
    CAPTURE(limit);
    write_zip(dir / "rasr.zip", text, 0, limit);
    CHECK(first_difference(slurp(dir / "rasr.zip"), python_zip(dir / "result.txt", dir / "python.zip", limit)) == "equal");
  }
  // The real limit leaves a small archive without any zip64 record.
  write_zip(dir / "rasr.zip", text, 0);
  const std::string plain = slurp(dir / "rasr.zip");
  CHECK(first_difference(plain, python_zip(dir / "result.txt", dir / "python.zip", rasr::formats::kZipfileZip64Limit)) == "equal");
  CHECK(plain.find("PK\x06\x06") == std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("zip writer: an abandoned archive leaves nothing behind") {
  const fs::path dir = fresh_dir("abandon");
  {
    rasr::formats::ZipEntryWriter writer(dir / "result.zip", "result.txt");
    writer.write("1.000000 2.500000\n");
  }
  CHECK(fs::is_empty(dir));
  fs::remove_all(dir);
}

#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "rasr/error.hpp"
#include "rasr/io/result_txt.hpp"

namespace fs = std::filesystem;
using rasr::io::format_result_line;
using rasr::io::load_result_txt;

namespace {

fs::path file(const std::string& name, const std::string& text) {
  static const rasr_test::ScratchFolder dir("io_result_txt");
  const fs::path p = dir.path / name;
  rasr_test::write(p, text);
  return p;
}

std::string error_of(const fs::path& p) {
  try {
    load_result_txt(p);
  } catch (const rasr::InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("result lines follow the reference's double formatting") {
  CHECK(format_result_line(40.0, 0.0) == "40.000000 0.000000");
  CHECK(format_result_line(-180.0, 92.5) == "-180.000000 92.500000");
  // %.9f first, then %.6f: 0.0000004999999 -> "0.000000500" -> 0.0000005 -> "0.000000" (ties to even).
  CHECK(format_result_line(0.0, 0.0000004999999) == "0.000000 0.000000");
  CHECK(format_result_line(0.0, 1.0000014999999) == "0.000000 1.000001");
}

TEST_CASE("append_result_line writes the line format_result_line gives, LF-ended") {
  std::string out;
  for (double d : {-132.5, -2.5, 0.0, 7.5, 92.5}) {
    for (double h : {-180.0, -20.0, 0.0, 40.0, 160.0}) {
      const std::string h6 = fmt::format("{:.6f}", h), d6 = fmt::format("{:.6f}", d);
      std::string line;
      rasr::io::append_result_line(line, h6, d6);
      CHECK(line == format_result_line(h, d) + "\n");
      out += line;
    }
  }
  // And reads back as the values it holds.
  const auto labels = load_result_txt(file("grid.txt", out));
  REQUIRE(labels.size() == 25);
  CHECK(labels[0].heading_deg == -180.0);
  CHECK(labels[0].distance_m == -132.5);
  CHECK(labels[24].heading_deg == 160.0);
  CHECK(labels[24].distance_m == 92.5);
}

TEST_CASE("load_result_txt: CRLF lines read, bad lines refused naming file and line") {
  const auto crlf = load_result_txt(file("crlf.txt", "20.000000 -2.500000\r\n-40.000000 5.000000\r\n"));
  REQUIRE(crlf.size() == 2);
  CHECK(crlf[1].heading_deg == -40.0);
  CHECK(crlf[1].distance_m == 5.0);

  const fs::path comma = file("comma.txt", "40.000000 -5.000000\n40.0,1.0\n");
  CHECK(error_of(comma) == comma.string() + ", line 2: expected \"heading distance\", got '40.0,1.0'");
  const fs::path nan = file("nan.txt", "20.0 -2.5\nnan 5.0\n");
  CHECK(error_of(nan) == nan.string() + ", line 2: heading and distance must be finite numbers, got 'nan 5.0'");
  const fs::path torn = file("torn.txt", "20.000000 -2.500000\n-40.000000 5.0");
  CHECK(error_of(torn) == torn.string() + ", line 2: torn last line (no line end): the file was cut off while being written");
  const fs::path empty = file("empty.txt", "");
  CHECK(error_of(empty) == empty.string() + ": empty (no predictions): nothing to score");
  CHECK_THROWS_AS(load_result_txt(file("dir/x.txt", "").parent_path()), rasr::Error);
}

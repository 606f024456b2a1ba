#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include <fmt/format.h>

#include "rasr/io/csv.hpp"
#include "rasr/io/csv_writer.hpp"
#include "file_helpers.hpp"

namespace fs = std::filesystem;
using rasr::io::CsvLine;
using rasr::io::LineEnd;

using rasr_test::read;

TEST_CASE("csv_writer: cells, quoting and line ends as Python's csv module writes them") {
  std::string out;
  CsvLine<std::string>(out, LineEnd::crlf)
      .integer(-12)
      .text("plain")
      .text("a,b")
      .text("say \"hi\"")
      .text("two\nlines")
      .empty()
      .python(0.1)
      .python(3.0)
      .python(1e-05)
      .python(std::numeric_limits<double>::quiet_NaN())
      .fixed(2.5, 6)
      .fixed(-0.0000004, 6)
      .raw("True")
      .end();
  CHECK(out == "-12,plain,\"a,b\",\"say \"\"hi\"\"\",\"two\nlines\",,0.1,3.0,1e-05,nan,2.500000,-0.000000,True\r\n");
  // An empty line, and LF ends; a second line appends.
  CsvLine<std::string>(out, LineEnd::lf).shortest(3.0).shortest(0.1).general(0.1f, 6).end();
  CHECK(out.substr(out.find("\r\n") + 2) == "3,0.1,0.1\n");
  // The same bytes into fmt's buffer.
  fmt::memory_buffer buf;
  CsvLine<fmt::memory_buffer>(buf, LineEnd::lf).shortest(3.0).shortest(0.1).general(0.1f, 6).end();
  CHECK(fmt::to_string(buf) == "3,0.1,0.1\n");
  CHECK(rasr::io::csv_header({"a", "b,c"}, LineEnd::crlf) == "a,\"b,c\"\r\n");
}

TEST_CASE("csv_writer: cells() appends cells another line rendered, none when empty") {
  std::string prefix;
  CsvLine<std::string>(prefix, LineEnd::crlf).text("s1").text("a,b").text("x");  // no end(): cells only
  CHECK(prefix == "s1,\"a,b\",x");
  std::string out;
  CsvLine<std::string>(out, LineEnd::crlf).cells(prefix).raw("1.5").end();
  CsvLine<std::string>(out, LineEnd::crlf).cells("").raw("2.5").end();
  CsvLine<std::string>(out, LineEnd::lf).raw("0").cells(prefix).cells("").end();
  CHECK(out == "s1,\"a,b\",x,1.5\r\n2.5\r\n0,s1,\"a,b\",x\n");
}

TEST_CASE("csv_writer: what CsvFile writes reads back cell for cell, and an uncommitted table leaves nothing") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_csv_writer_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const fs::path path = dir / "t.csv";
  {
    rasr::io::CsvFile file(path);
    std::string lines = rasr::io::csv_header({"id", "name", "x"}, LineEnd::crlf);
    for (int i = 0; i < 3; ++i) {
      CsvLine<std::string>(lines, LineEnd::crlf).integer(i).text(i == 1 ? "a,\"b\"" : "c").python(i / 3.0).end();
      file.write_if_large(lines);
    }
    file.write_all(lines);
    CHECK(lines.empty());
    CHECK_FALSE(fs::exists(path));  // not before commit()
    file.commit();
  }
  rasr::io::CsvReader csv(path);
  CHECK(csv.header() == std::vector<std::string>{"id", "name", "x"});
  for (int i = 0; i < 3; ++i) {
    REQUIRE(csv.next());
    CHECK(csv.field(0) == std::to_string(i));
    CHECK(csv.field(1) == (i == 1 ? "a,\"b\"" : "c"));
    CHECK(csv.number(2) == i / 3.0);  // repr reads back to the same double
  }
  CHECK_FALSE(csv.next());
  const std::string before = read(path);
  {
    rasr::io::CsvFile again(path);
    again.write("half a table");
  }  // destroyed without commit(): the old table stays, no temporary is left
  CHECK(read(path) == before);
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  CHECK(entries == 1);
  fs::remove_all(dir);
}

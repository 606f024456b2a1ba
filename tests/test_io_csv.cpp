#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"

namespace fs = std::filesystem;

namespace {
fs::path write_temp(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("rasr_test_csv_" + name);
  std::ofstream(p, std::ios::binary) << text;
  return p;
}
}  // namespace

TEST_CASE("CSV: header, fields, CRLF and blank lines") {
  const auto p = write_temp("basic.csv", "\xEF\xBB\xBF" "a, b ,c\r\n1,2,3\r\n\r\n4,,6\n");
  rasr::io::CsvReader r(p);
  CHECK(r.header() == std::vector<std::string>{"a", "b", "c"});
  CHECK(r.column("b") == std::size_t{1});
  CHECK_FALSE(r.column("d").has_value());
  CHECK_THROWS_WITH(r.require_column("d"), Catch::Contains("rasr_test_csv_basic.csv: missing column 'd'"));
  REQUIRE(r.next());
  CHECK(r.field(0) == "1");
  CHECK(r.field(2) == "3");
  CHECK(r.row_number() == 1);
  REQUIRE(r.next());
  CHECK(r.row_number() == 2);
  CHECK(r.line_number() == 4);
  CHECK(r.field(1).empty());
  CHECK(r.field(2) == "6");
  CHECK_THROWS_WITH(r.field(3), Catch::Contains("row 2 (line 4)") && Catch::Contains("has 3 fields"));
  CHECK_THROWS_WITH(r.number(1), Catch::Contains("row 2") && Catch::Contains("column 'b'") && Catch::Contains("not a number"));
  CHECK_FALSE(r.next());
  CHECK(r.bytes_read() == r.file_size());
  fs::remove(p);
}

TEST_CASE("CSV: quoted fields with commas, quotes and newlines") {
  const auto p = write_temp("quoted.csv", "id,text,v\n1,\"a,b\",2\n2,\"say \"\"hi\"\"\",3\n3,\"two\nlines\",4\n4,\"\",5\n");
  rasr::io::CsvReader r(p);
  REQUIRE(r.next());
  CHECK(r.field(1) == "a,b");
  CHECK(r.field(2) == "2");
  REQUIRE(r.next());
  CHECK(r.field(1) == "say \"hi\"");
  REQUIRE(r.next());
  CHECK(r.field(1) == "two\nlines");
  CHECK(r.field(2) == "4");
  REQUIRE(r.next());
  CHECK(r.field(1).empty());
  CHECK(r.fields() == 3);
  CHECK_FALSE(r.next());
  fs::remove(p);
}

TEST_CASE("CSV: rows longer than the read buffer and many rows") {
  std::string text = "k,v\n";
  const std::string big(5 << 20, 'x');  // larger than one 4 MiB read
  text += big + ",1\n";
  for (int i = 0; i < 100000; ++i) text += std::to_string(i) + "," + std::to_string(i * 0.5) + "\n";
  const auto p = write_temp("big.csv", text);
  rasr::io::CsvReader r(p);
  REQUIRE(r.next());
  CHECK(r.field(0).size() == big.size());
  double sum = 0;
  std::size_t rows = 0;
  while (r.next()) {
    sum += r.number(1);
    ++rows;
  }
  CHECK(rows == 100000);
  CHECK(sum == 0.5 * 99999.0 * 100000.0 / 2.0);
  fs::remove(p);
}

TEST_CASE("CSV: errors name the file") {
  CHECK_THROWS_WITH(rasr::io::CsvReader("/nonexistent/x.csv"), Catch::Contains("/nonexistent/x.csv: cannot open"));
  const auto p = write_temp("empty.csv", "");
  CHECK_THROWS_WITH(rasr::io::CsvReader(p), Catch::Contains("empty file"));
  fs::remove(p);
}

TEST_CASE("numbers parse as Python's float() does") {
  double v = 0;
  CHECK(rasr::io::try_parse_double(" 1.5 ", v));
  CHECK(v == 1.5);
  CHECK(rasr::io::try_parse_double("+2e3", v));
  CHECK(v == 2000.0);
  CHECK(rasr::io::try_parse_double("-0.040407", v));
  CHECK(v == -0.040407);
  CHECK(rasr::io::try_parse_double("nan", v));
  CHECK(std::isnan(v));
  CHECK(rasr::io::try_parse_double("-inf", v));
  CHECK(v == -INFINITY);
  CHECK(rasr::io::try_parse_double("Infinity", v));
  CHECK(v == INFINITY);
  CHECK(rasr::io::try_parse_double("1e999", v));
  CHECK(v == INFINITY);
  CHECK_FALSE(rasr::io::try_parse_double("", v));
  CHECK_FALSE(rasr::io::try_parse_double("1.5x", v));
  CHECK_FALSE(rasr::io::try_parse_double("+-1", v));
  CHECK_FALSE(rasr::io::try_parse_double("0x10", v));
  CHECK_THROWS_WITH(rasr::io::parse_double("abc", "f.csv row 3"), Catch::Equals("f.csv row 3: 'abc' is not a number"));
  CHECK(rasr::io::parse_int(" 42", "x") == 42);
  CHECK_THROWS_WITH(rasr::io::parse_int("4.2", "x"), Catch::Contains("not a whole number"));
}

namespace {
// The message of the InputError that reading all of `text` throws ("" when none is thrown).
std::string read_all_error(const std::string& name, const std::string& text) {
  const auto p = write_temp(name, text);
  try {
    rasr::io::CsvReader r(p);
    while (r.next()) {
    }
  } catch (const rasr::InputError& e) {
    fs::remove(p);
    return e.what();
  }
  fs::remove(p);
  return "";
}
}  // namespace

TEST_CASE("CSV: strict tables name file, row, line and column") {
  using Catch::Contains;
  // An unterminated quote, found at the end of the file, names the row where the field opens.
  CHECK_THAT(read_all_error("unterminated.csv", "a,b\n1,2\n3,\"open\n4,5\n"),
             Contains("rasr_test_csv_unterminated.csv, row 2 (line 3), column 'b'") && Contains("unterminated quote"));
  // A quote inside an unquoted field.
  CHECK_THAT(read_all_error("inner_quote.csv", "a,b\n1,2\n3,4\"5\"\n"),
             Contains("row 2 (line 3), column 'b'") && Contains("quote inside an unquoted field"));
  // Text after a closing quote.
  CHECK_THAT(read_all_error("after_quote.csv", "a,b\n\"1\"x,2\n"),
             Contains("row 1 (line 2), column 'a'") && Contains("after the closing quote"));
  // Too many and too few fields.
  CHECK_THAT(read_all_error("extra.csv", "a,b\n1,2\n3,4,5\n"),
             Contains("row 2 (line 3), column 3") && Contains("has 3 fields, the header has 2"));
  CHECK_THAT(read_all_error("missing.csv", "a,b,c\n1,2,3\n4,5\n"),
             Contains("row 2 (line 3), column 'c'") && Contains("has 2 fields, the header has 3"));
  // Duplicate header names.
  CHECK_THAT(read_all_error("dup.csv", "id,range_pred,range_pred\n1,2,3\n"),
             Contains("header (line 1), column 3") && Contains("duplicate column name 'range_pred' (also column 2)"));
  // Line numbers count physical lines: a quoted field spanning two lines moves the next row's line.
  CHECK_THAT(read_all_error("multiline.csv", "a,b\n\"x\ny\",1\n2\n"), Contains("row 2 (line 4)"));
  // A well-formed table reads without error.
  CHECK(read_all_error("fine.csv", "a,b\n\"x,\"\"y\"\"\",1\n\n2,3\n").empty());
}

TEST_CASE("csv_field quotes what needs it and the reader reads it back") {
  CHECK(rasr::io::csv_field("plain") == "plain");
  CHECK(rasr::io::csv_field("a,b") == "\"a,b\"");
  CHECK(rasr::io::csv_field("say \"hi\"") == "\"say \"\"hi\"\"\"");
  const std::string nasty = "x,\"y\"\nz";
  const auto p = write_temp("roundtrip.csv", "k,v\r\n" + rasr::io::csv_field(nasty) + ",1\r\n");
  rasr::io::CsvReader r(p);
  REQUIRE(r.next());
  CHECK(r.field(0) == nasty);
  fs::remove(p);
}

namespace {
// Every field view of the current row lies inside row_text().
bool fields_inside_row_text(const rasr::io::CsvReader& r) {
  const std::string_view row = r.row_text();
  for (std::size_t i = 0; i < r.fields(); ++i) {
    const std::string_view f = r.field(i);
    if (f.data() < row.data() || f.data() + f.size() > row.data() + row.size()) return false;
  }
  return true;
}
}  // namespace

TEST_CASE("CSV: fields lie in row_text, quoted or not, across read chunks") {
  // Rows of varying width past several 4 MiB reads, with CRLF, empty, quoted and blank lines
  // mixed in, so records straddle chunk boundaries at every kind of byte.
  std::string text = "id,a,b,c\r\n";
  std::vector<std::array<std::string, 4>> expected;
  for (int i = 0; text.size() < (std::size_t{9} << 20); ++i) {
    std::array<std::string, 4> row = {std::to_string(i), std::string(static_cast<std::size_t>(i % 53), 'v'),
                                      i % 7 == 0 ? "" : std::to_string(i * 0.25), std::to_string(i % 11)};
    if (i % 101 == 0) row[1] = "x,\"y\"";
    expected.push_back(row);
    text += row[0] + "," + (i % 101 == 0 ? rasr::io::csv_field(row[1]) : row[1]) + "," + row[2] + "," + row[3];
    text += i % 3 == 0 ? "\r\n" : "\n";
    if (i % 997 == 0) text += "\n";
  }
  const auto p = write_temp("chunks.csv", text);
  rasr::io::CsvReader r(p);
  std::size_t n = 0, bad = 0, outside = 0;
  while (r.next()) {
    REQUIRE(n < expected.size());
    for (std::size_t j = 0; j < 4; ++j) bad += r.field(j) != expected[n][j];
    outside += !fields_inside_row_text(r);
    ++n;
  }
  CHECK(n == expected.size());
  CHECK(bad == 0);
  CHECK(outside == 0);
  CHECK(r.bytes_read() == r.file_size());
  CHECK(r.row_text().empty());  // after the end
  fs::remove(p);
}

TEST_CASE("CSV: a header longer than the first read") {
  std::string header, row;
  for (int j = 0; j < 20000; ++j) {  // ~170 KB of header, more than the reader's first read
    header += (j ? "," : "") + ("column_" + std::to_string(j));
    row += (j ? "," : "") + std::to_string(j);
  }
  const auto p = write_temp("wide.csv", header + "\n" + row + "\n");
  rasr::io::CsvReader r(p);
  REQUIRE(r.header().size() == 20000);
  CHECK(r.header().back() == "column_19999");
  REQUIRE(r.next());
  CHECK(r.number(19999) == 19999.0);
  CHECK(r.row_text() == row);
  CHECK_FALSE(r.next());
  fs::remove(p);
}

TEST_CASE("csv_field quotes what the reference's csv module quotes", "[csv]") {
  CHECK(rasr::io::csv_field("plain") == "plain");
  CHECK(rasr::io::csv_field("a,b") == "\"a,b\"");
  CHECK(rasr::io::csv_field("say \"hi\"") == "\"say \"\"hi\"\"\"");
}

#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/io/csv.hpp"

namespace fs = std::filesystem;

namespace {
fs::path write_temp(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("rasr_test_csv_" + name);
  std::ofstream(p, std::ios::binary) << text;
  return p;
}
}  // namespace

TEST_CASE("CSV: header, fields, CRLF, blank lines and a missing final newline") {
  const auto p = write_temp("basic.csv", "\xEF\xBB\xBF" "a, b ,c\r\n1,2,3\r\n\r\n4,,6");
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

TEST_CASE("AtomicFile: nothing appears before commit, nothing is left after a failure") {
  const fs::path dir = fs::temp_directory_path() / "rasr_test_atomic";
  fs::remove_all(dir);
  {
    rasr::formats::AtomicFile f(dir / "out.txt");
    f.write("partial");
    CHECK_FALSE(fs::exists(dir / "out.txt"));
  }  // destroyed without commit
  CHECK_FALSE(fs::exists(dir / "out.txt"));
  CHECK(fs::is_empty(dir));
  rasr::formats::write_file_atomically(dir / "out.txt", "old");
  {
    rasr::formats::AtomicFile f(dir / "out.txt");
    f.write("new content");
  }
  std::ifstream in(dir / "out.txt");
  std::string content;
  std::getline(in, content);
  CHECK(content == "old");
  rasr::formats::write_file_atomically(dir / "out.txt", "new");
  std::ifstream in2(dir / "out.txt");
  std::getline(in2, content);
  CHECK(content == "new");
  fs::remove_all(dir);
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

TEST_CASE("AtomicFile: unique temporaries, the final mode, symlinks replaced not followed") {
  const fs::path dir = fs::temp_directory_path() / "rasr_test_atomic2";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path target = dir / "out.txt";
  {
    // Two writers of one path at once: distinct temporaries in the target's folder.
    rasr::formats::AtomicFile a(target), b(target);
    CHECK(a.temporary() != b.temporary());
    CHECK(a.temporary().parent_path() == dir);
    CHECK_FALSE(fs::is_symlink(a.temporary()));
    a.write("from a");
    b.write("from b");
    a.commit();
    b.commit();
  }
  std::ifstream in(target);
  std::string content;
  std::getline(in, content);
  CHECK(content == "from b");
  // The target's mode survives a rewrite.
  fs::permissions(target, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  rasr::formats::write_file_atomically(target, "again");
  CHECK((fs::status(target).permissions() & fs::perms::all) ==
        (fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read));
  // A symlink at the target is replaced by the file; what it pointed to is untouched.
  const fs::path victim = dir / "victim.txt";
  rasr::formats::write_file_atomically(victim, "keep");
  fs::remove(target);
  fs::create_symlink(victim, target);
  rasr::formats::write_file_atomically(target, "new");
  CHECK_FALSE(fs::is_symlink(target));
  std::ifstream v(victim);
  std::getline(v, content);
  CHECK(content == "keep");
  // Nothing but the two files is left behind.
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  CHECK(entries == 2);
  fs::remove_all(dir);
}

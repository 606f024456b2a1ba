#pragma once
// Streaming CSV reading for large tables (millions of rows, hundreds of columns): one buffered
// pass, fields handed out as string_views into the current row, RFC 4180 quoting supported.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rasr::io {

// Parses a decimal or scientific number as Python's float() does (surrounding blanks, a leading
// '+', "nan", "inf", "infinity" in any case); false when the text is not a number.
bool try_parse_double(std::string_view text, double& out) noexcept;

// As try_parse_double, but throws rasr::InputError with `context` when the text is not a number.
double parse_double(std::string_view text, std::string_view context);

// Parses a whole number (blanks and a leading '+' allowed); throws rasr::InputError with context.
long long parse_int(std::string_view text, std::string_view context);

// A CSV field, quoted (RFC 4180) when it holds a comma, quote or line break, as Python's csv
// writer (QUOTE_MINIMAL) does.
std::string csv_field(std::string_view text);

// Reads RFC 4180 tables strictly: an unterminated quote, a quote inside an unquoted field, text
// after a closing quote, a row with more or fewer fields than the header, duplicate header
// names, a torn last line (a last record without a line end: the file was cut off while being
// written) and a record longer than formats::kMaxCsvRecordBytes are rasr::InputErrors naming the
// file, the data row (1-based; the header is row 0), the file line the record starts on, and the
// column. Only a regular file is opened (formats/input_file.hpp).
class CsvReader {
 public:
  // Opens `path` and reads its header line. Throws rasr::InputError naming the file when it
  // cannot be opened or has no header.
  explicit CsvReader(const std::filesystem::path& path);
  ~CsvReader();
  CsvReader(const CsvReader&) = delete;
  CsvReader& operator=(const CsvReader&) = delete;
  CsvReader(CsvReader&&) noexcept;
  CsvReader& operator=(CsvReader&&) noexcept;

  const std::filesystem::path& path() const noexcept;
  const std::vector<std::string>& header() const noexcept;
  std::optional<std::size_t> column(std::string_view name) const noexcept;
  // The index of `name`; throws rasr::InputError naming the file and the column when absent.
  std::size_t require_column(std::string_view name) const;

  // Advances to the next data row; false at the end of the file. Blank lines are skipped.
  bool next();
  std::size_t fields() const noexcept;
  // Field i of the current row; throws rasr::InputError naming file, row and column when the row
  // is shorter. The view stays valid until the next call to next().
  std::string_view field(std::size_t i) const;
  // The bytes that every field view of the current row lies in (the record itself, or its
  // unquoted copy), so a reader can copy a row at once and keep its fields as offsets.
  std::string_view row_text() const noexcept;
  // Field i parsed as a number; the error names file, row and column.
  double number(std::size_t i) const;

  // 1-based data row index of the current row (the header is row 0) and its line in the file.
  std::size_t row_number() const noexcept;
  std::size_t line_number() const noexcept;
  // "FILE, row N (line L)" for error messages.
  std::string where() const;
  std::string where(std::size_t column_index) const;

  std::uint64_t bytes_read() const noexcept;
  std::uint64_t file_size() const noexcept;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace rasr::io

#pragma once
// The one CSV writer of every table rasr writes: CsvLine builds a line cell by cell (text cells
// quoted as Python's csv module quotes them, numbers in the table's format), CsvFile takes the
// lines to the file, written to a temporary name and renamed over the target on commit(). The
// reference's tables end their lines in CRLF (its csv module), rasr's own tables in LF; each
// table says which (LineEnd), and its column names come from its own header (pair_table.hpp for
// the per-pair files).
#include <charconv>
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/formats/atomic_file.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/format.hpp"

namespace rasr::io {

enum class LineEnd { lf, crlf };

// fmt's "{}" of a double.
std::string shortest_float(double value);
// fmt's "{:.<precision>g}" of a float.
std::string general_float(float value, int precision);

// Appends one line to `out` (std::string, fmt::memory_buffer: anything with push_back and
// append(first, last)); end() closes it. Cells are separated by ','.
template <class Buffer>
class CsvLine {
 public:
  CsvLine(Buffer& out, LineEnd end) : out_(out), end_(end) {}

  // A text cell, quoted (RFC 4180) when it holds a comma, quote or line break.
  CsvLine& text(std::string_view s) {
    separate();
    if (s.find_first_of(",\"\r\n") == std::string_view::npos) {
      put(s);
    } else {
      put(csv_field(s));
    }
    return *this;
  }
  // A cell already in its table's format (a number text, True/False).
  CsvLine& raw(std::string_view s) {
    separate();
    put(s);
    return *this;
  }
  // Cells that another CsvLine rendered (quoted, joined by ','), as they are; an empty text adds
  // none. A writer that repeats a row's leading cells renders them once.
  CsvLine& cells(std::string_view rendered) {
    if (rendered.empty()) return *this;
    separate();
    put(rendered);
    return *this;
  }
  // A double as Python's repr (the reference's tables).
  CsvLine& python(double v) { return raw(python_float(v)); }
  // A double as fmt's "{}" (the shortest text that reads back; "3" for 3.0): rasr's own tables.
  CsvLine& shortest(double v) { return raw(shortest_float(v)); }
  // A double as "%.<precision>f".
  CsvLine& fixed(double v, int precision) {
    separate();
    append_fixed(out_, v, precision);
    return *this;
  }
  CsvLine& general(float v, int precision) { return raw(general_float(v, precision)); }
  CsvLine& integer(long long v) {
    separate();
    char text[24];
    const auto r = std::to_chars(text, text + sizeof text, v);
    out_.append(text, r.ptr);
    return *this;
  }
  CsvLine& empty() {
    separate();
    return *this;
  }
  // Every cell of `cells` as text.
  CsvLine& texts(const std::vector<std::string>& cells) {
    for (const std::string& c : cells) text(c);
    return *this;
  }
  void end() {
    if (end_ == LineEnd::crlf) out_.push_back('\r');
    out_.push_back('\n');
  }

 private:
  void separate() {
    if (started_) out_.push_back(',');
    started_ = true;
  }
  void put(std::string_view s) { out_.append(s.data(), s.data() + s.size()); }

  Buffer& out_;
  LineEnd end_;
  bool started_ = false;
};

// A header line: `columns` as text cells.
std::string csv_header(const std::vector<std::string>& columns, LineEnd end);

// A table being written: lines (built with CsvLine) go to a temporary beside `path`; commit()
// renames it onto `path`. Destroyed without commit(), the temporary is removed and `path` is
// untouched. Throws rasr::IoError naming the file.
class CsvFile {
 public:
  explicit CsvFile(std::filesystem::path path) : file_(std::move(path)) {}

  void write(std::string_view lines) { file_.write(lines); }
  void write(const char* data, std::size_t size) { file_.write(data, size); }
  // Writes and clears `lines` once it holds 1 MiB or more: memory stays bounded on long tables.
  template <class Buffer>
  void write_if_large(Buffer& lines) {
    if (lines.size() >= (std::size_t{1} << 20)) write_all(lines);
  }
  template <class Buffer>
  void write_all(Buffer& lines) {
    file_.write(lines.data(), lines.size());
    lines.clear();
  }
  void commit() { file_.commit(); }
  const std::filesystem::path& path() const noexcept { return file_.target(); }

 private:
  formats::AtomicFile file_;
};

}  // namespace rasr::io
